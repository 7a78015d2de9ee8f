// dtfcn: the command-line tool.
//
//   dtfcn synth --out DIR [--sequences 70] [--seed 1] [--fps 60] [--template FILE.bvh]
//   dtfcn inspect FILE.bvh|FILE.c3d|FILE.amc...
//   dtfcn dataset DIR
//   dtfcn segment|stream|ingest|render|view|models|health ... [--server HOST:PORT]
//   dtfcn train submit|watch|list|cancel ... [--trainer HOST:PORT]
//   dtfcn schema
//
// Exit codes (client/cli/exit_code.h): 0 done, 1 inputs or work failed,
// 2 usage error, 3 a service unavailable.
//
// Flags live here (and the training ones in model/train/train_flags.cc); the
// commands are functions in the other files of this folder, over model/'s
// file formats (no LibTorch) or client/lib (against the services). Local
// training and evaluation are dtfcn-trainer's (`dtfcn-trainer train|eval`);
// `dtfcn train --data` and `dtfcn eval` still run them, through that binary.
#include <unistd.h>

#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "absl/flags/commandlineflag.h"
#include "absl/flags/flag.h"
#include "absl/flags/internal/parse.h"
#include "absl/flags/internal/usage.h"
#include "absl/flags/parse.h"
#include "absl/flags/reflection.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/strip.h"
#include "client/cli/data_commands.h"
#include "client/cli/exit_code.h"
#include "client/cli/ingest_command.h"
#include "client/cli/moved_commands.h"
#include "client/cli/render_command.h"
#include "client/cli/view_command.h"
#include "client/cli/schema_command.h"
#include "client/cli/segment_command.h"
#include "client/cli/service_commands.h"
#include "client/cli/stream_command.h"
#include "model/synth/synth.h"
#include "model/train/train_flags.h"
#include "model/util/file_util.h"
#include "model/util/status_macros.h"

ABSL_FLAG(std::string, out, "",
          "synth: output dataset folder; ingest: JSON-lines file, or SQLite (.sqlite, .sqlite3, .db); view: the "
          "pages' folder");
ABSL_FLAG(int, sequences, 70, "synth: number of sequences");
ABSL_FLAG(double, fps, 60.0, "synth: frame rate of the generated recordings");
ABSL_FLAG(int64_t, min_frames, 600, "synth: shortest sequence, in frames");
ABSL_FLAG(int64_t, max_frames, 1500, "synth: longest sequence, in frames");
ABSL_FLAG(std::string, template_bvh, "",
          "synth: animate the hierarchy of this BVH file instead of the CMU skeleton");
ABSL_FLAG(std::vector<std::string>, motions, {},
          "synth: extra motions, labelled after the paper's ten: jump, run, sit_down (comma-separated; none by "
          "default)");
ABSL_FLAG(double, stance_knee, dtfcn::kDefaultStanceKneeDegrees,
          "synth: peak knee flexion of the stance leg in walking steps, degrees (real walkers: 15-20; the default "
          "keeps the takes as they were)");
ABSL_FLAG(std::vector<std::string>, without, {},
          "synth: paper motions left out (turn; reach = reach and retrieve), for a model that never saw them");

ABSL_FLAG(std::string, data, "", "train submit: dataset name on the trainer");
ABSL_FLAG(std::string, model, "", "segment, stream, ingest, render: model name; train submit: the model to publish");
ABSL_FLAG(std::string, server, "127.0.0.1:8500", "segment: dtfcn-server address");
ABSL_FLAG(int64_t, version, 0, "segment: model version (0 = the latest)");
ABSL_FLAG(std::string, format, "table",
          "segment, models, health, train list: table, json or csv; models NAME, train submit|watch|cancel: "
          "table or json (JSON records: `dtfcn schema`)");
ABSL_FLAG(double, rate, -1, "stream: frames sent per second (-1 = the file's rate, 0 = as fast as possible)");
ABSL_FLAG(std::string, labels, "",
          "render: .segments or .frames file of the take's true labels, or \"events\": a C3D's heel-strike events "
          "(heel strike to heel strike steps); view: one take's .segments or .frames file (default: a C3D's "
          "foot events)");
ABSL_FLAG(std::string, o, "", "render: output PNG (same as --out)");
ABSL_FLAG(int, jobs, 4, "ingest: files segmented at once");
ABSL_FLAG(int, chunk_frames, 1, "stream: frames per message");
ABSL_FLAG(double, reconnect_seconds, 30,
          "stream, ingest: how long to keep reconnecting to a server that went away (restart, drain)");
ABSL_FLAG(std::string, skeleton_map, "",
          "segment, ingest, stream, render, inspect: for a model of the canonical body, the skeleton map of the takes' "
          "rig: a map file, or a built-in map's name (cmu, cmu-asf, boxing, qualisys, plug-in-gait, mixamo, biped, "
          "canonical); empty or auto = the built-in map that fits best, else one found from the rig's joint names "
          "and hierarchy");
ABSL_FLAG(std::string, asf, "",
          "inspect, segment, stream, ingest, render, view: the ASF skeleton of AMC takes (empty = NN.asf beside "
          "NN_MM.amc, or the only .asf in the take's folder)");
ABSL_FLAG(std::string, write_map, "",
          "inspect: write the skeleton map the take is read with (found, built-in or --skeleton_map) to this file, "
          "to edit and pass back as --skeleton_map");
ABSL_FLAG(bool, allow_truncated, false,
          "inspect: read the frames a truncated C3D file holds (with a warning) instead of refusing it");
ABSL_FLAG(bool, probabilities, false, "segment: with --format json, also per-frame label probabilities");
ABSL_FLAG(bool, no_unknown, false,
          "segment, ingest, stream: never label motion unlike the model's training data `unknown` (the server "
          "flags it by default, for versions with a novelty model)");
ABSL_FLAG(std::string, trainer, "127.0.0.1:8501", "train submit|watch|list|cancel, health: dtfcn-trainer address");
ABSL_FLAG(std::string, token_file, "", "train submit|cancel: file with the trainer's bearer token");
ABSL_FLAG(std::string, tls_ca, "", "PEM CA of the services' certificates (enables TLS)");
ABSL_FLAG(std::string, tls_cert, "", "PEM client certificate for mutual TLS (with --tls_key)");
ABSL_FLAG(std::string, tls_key, "", "PEM key of --tls_cert");
ABSL_FLAG(std::string, publish, "always", "train submit: never, always or if_better");
ABSL_FLAG(double, min_accuracy, 0, "train submit: with --publish if_better, the least mean CV test accuracy (percent)");
ABSL_FLAG(double, min_improvement, 0, "train submit: with --publish if_better, points over the current version");
ABSL_FLAG(bool, watch, false, "train submit: follow the job to its end");
ABSL_FLAG(std::string, state, "", "train list: only jobs in this state (queued, running, succeeded, failed, cancelled)");

namespace {

using Operands = std::vector<std::string>;

// The whole command line, for the dataset's record of how it was made (synth).
std::string& CommandLine() {
  static auto* line = new std::string;
  return *line;
}

absl::StatusOr<dtfcn::client::ConnectOptions> ConnectOptionsFor(const std::string& target) {
  if (target.empty()) return dtfcn::cli::UsageError("an empty service address (--server, --trainer)");
  if (!absl::GetFlag(FLAGS_tls_cert).empty() && absl::GetFlag(FLAGS_tls_ca).empty()) {
    return dtfcn::cli::UsageError("--tls_cert needs --tls_ca too");
  }
  dtfcn::client::ConnectOptions o;
  o.target = target;
  o.tls_ca = absl::GetFlag(FLAGS_tls_ca);
  o.tls_cert = absl::GetFlag(FLAGS_tls_cert);
  o.tls_key = absl::GetFlag(FLAGS_tls_key);
  if (const std::string file = absl::GetFlag(FLAGS_token_file); !file.empty()) {
    auto token = dtfcn::ReadFile(file);
    if (!token.ok()) return token.status();
    o.token = std::string(absl::StripAsciiWhitespace(*token));
  }
  return o;
}

// Fills options->server from --server and the TLS/token flags.
template <typename Options>
absl::Status SetServer(Options* options) {
  auto server = ConnectOptionsFor(absl::GetFlag(FLAGS_server));
  if (!server.ok()) return server.status();
  options->server = *std::move(server);
  return absl::OkStatus();
}

// A command of one operand against dtfcn-server: run(operand, options, std::cout).
template <typename Options, typename Run>
absl::Status RunOnOne(const Operands& operands, const char* usage, Options options, Run run) {
  if (operands.size() != 1) return dtfcn::cli::UsageError(usage);
  if (absl::Status s = SetServer(&options); !s.ok()) return s;
  return run(operands[0], options, std::cout);
}

absl::Status Synth(const Operands&) {
  dtfcn::cli::SynthCommandOptions options;
  options.out_dir = absl::GetFlag(FLAGS_out);
  options.synth.num_sequences = absl::GetFlag(FLAGS_sequences);
  options.synth.seed = absl::GetFlag(FLAGS_seed);
  options.synth.frame_rate = absl::GetFlag(FLAGS_fps);
  options.synth.min_frames = absl::GetFlag(FLAGS_min_frames);
  options.synth.max_frames = absl::GetFlag(FLAGS_max_frames);
  options.template_bvh = absl::GetFlag(FLAGS_template_bvh);
  options.synth.extra_motions = absl::GetFlag(FLAGS_motions);
  options.synth.without = absl::GetFlag(FLAGS_without);
  options.synth.stance_knee_degrees = absl::GetFlag(FLAGS_stance_knee);
  options.command_line = CommandLine();
  return dtfcn::cli::RunSynth(options, std::cout);
}

// --skeleton_map as the wire wants it: a file's text, or the name as given.
absl::StatusOr<std::string> SkeletonMapFlag() {
  const std::string value = absl::GetFlag(FLAGS_skeleton_map);
  if (std::error_code ec; value.empty() || !std::filesystem::is_regular_file(value, ec)) return value;
  return dtfcn::ReadFile(value);
}

absl::Status Segment(const Operands& operands) {
  dtfcn::cli::SegmentCommandOptions options;
  ASSIGN_OR_RETURN(options.take.skeleton_map, SkeletonMapFlag());
  options.take.model = absl::GetFlag(FLAGS_model);
  options.take.version = absl::GetFlag(FLAGS_version);
  options.take.probabilities = absl::GetFlag(FLAGS_probabilities);
  options.take.no_unknown = absl::GetFlag(FLAGS_no_unknown);
  options.take.asf = absl::GetFlag(FLAGS_asf);
  options.format = absl::GetFlag(FLAGS_format);
  RETURN_IF_ERROR(SetServer(&options));
  return dtfcn::cli::RunSegment(operands, options, std::cout, std::cerr);
}

absl::Status Ingest(const Operands& operands) {
  dtfcn::cli::IngestCommandOptions options;
  ASSIGN_OR_RETURN(options.skeleton_map, SkeletonMapFlag());
  options.model = absl::GetFlag(FLAGS_model);
  options.out_path = absl::GetFlag(FLAGS_out);
  options.jobs = absl::GetFlag(FLAGS_jobs);
  options.progress_bar = ::isatty(STDOUT_FILENO);
  options.reconnect_seconds = absl::GetFlag(FLAGS_reconnect_seconds);
  options.no_unknown = absl::GetFlag(FLAGS_no_unknown);
  options.asf = absl::GetFlag(FLAGS_asf);
  return RunOnOne(operands, "usage: dtfcn ingest DIR --out FILE.jsonl|FILE.sqlite [--jobs N] [--server HOST:PORT]", options,
                  dtfcn::cli::RunIngest);
}

absl::Status Render(const Operands& operands) {
  dtfcn::cli::RenderCommandOptions options;
  ASSIGN_OR_RETURN(options.skeleton_map, SkeletonMapFlag());
  options.out_path = absl::GetFlag(FLAGS_o).empty() ? absl::GetFlag(FLAGS_out) : absl::GetFlag(FLAGS_o);
  options.labels_path = absl::GetFlag(FLAGS_labels);
  options.model = absl::GetFlag(FLAGS_model);
  options.asf = absl::GetFlag(FLAGS_asf);
  return RunOnOne(operands, "usage: dtfcn render FILE.bvh|FILE.c3d|FILE.amc -o take.png [--labels L] [--model M]", options,
                  dtfcn::cli::RunRender);
}

absl::Status View(const Operands& operands) {
  dtfcn::cli::ViewCommandOptions options;
  ASSIGN_OR_RETURN(options.skeleton_map, SkeletonMapFlag());
  options.out_dir = absl::GetFlag(FLAGS_out);
  options.labels_path = absl::GetFlag(FLAGS_labels);
  options.model = absl::GetFlag(FLAGS_model);
  options.asf = absl::GetFlag(FLAGS_asf);
  if (absl::Status s = SetServer(&options); !s.ok()) return s;
  return dtfcn::cli::RunView(operands, options, std::cout);
}

absl::Status Stream(const Operands& operands) {
  dtfcn::cli::StreamCommandOptions options;
  ASSIGN_OR_RETURN(options.skeleton_map, SkeletonMapFlag());
  options.model = absl::GetFlag(FLAGS_model);
  options.version = absl::GetFlag(FLAGS_version);
  options.rate = absl::GetFlag(FLAGS_rate);
  options.chunk_frames = absl::GetFlag(FLAGS_chunk_frames);
  options.reconnect_seconds = absl::GetFlag(FLAGS_reconnect_seconds);
  options.no_unknown = absl::GetFlag(FLAGS_no_unknown);
  options.asf = absl::GetFlag(FLAGS_asf);
  if (operands.empty()) {
    return dtfcn::cli::UsageError("usage: dtfcn stream FILE.bvh|FILE.c3d|FILE.amc... [--rate HZ] [--server HOST:PORT]");
  }
  if (absl::Status s = SetServer(&options); !s.ok()) return s;
  return dtfcn::cli::RunStream(operands, options, std::cout);
}

absl::Status Schema(const Operands& operands) {
  if (!operands.empty()) return dtfcn::cli::UsageError("usage: dtfcn schema");
  return dtfcn::cli::RunSchema(std::cout);
}

absl::Status Maps(const Operands& operands) { return dtfcn::cli::RunMaps(operands, std::cout); }

absl::Status Inspect(const Operands& operands) {
  dtfcn::cli::InspectCommandOptions options;
  options.allow_truncated = absl::GetFlag(FLAGS_allow_truncated);
  ASSIGN_OR_RETURN(options.skeleton_map, SkeletonMapFlag());
  options.write_map = absl::GetFlag(FLAGS_write_map);
  options.asf = absl::GetFlag(FLAGS_asf);
  return dtfcn::cli::RunInspect(operands, options, std::cout);
}

absl::Status DatasetSummary(const Operands& operands) {
  if (operands.size() != 1) return dtfcn::cli::UsageError("usage: dtfcn dataset DIR");
  return dtfcn::cli::RunDatasetSummary(operands[0], std::cout);
}

absl::Status Models(const Operands& operands) {
  ASSIGN_OR_RETURN(const dtfcn::client::ConnectOptions server, ConnectOptionsFor(absl::GetFlag(FLAGS_server)));
  return dtfcn::cli::RunModels(server, operands, absl::GetFlag(FLAGS_format), std::cout);
}

absl::Status Health(const Operands&) {
  ASSIGN_OR_RETURN(const dtfcn::client::ConnectOptions server, ConnectOptionsFor(absl::GetFlag(FLAGS_server)));
  ASSIGN_OR_RETURN(const dtfcn::client::ConnectOptions trainer, ConnectOptionsFor(absl::GetFlag(FLAGS_trainer)));
  return dtfcn::cli::RunHealth(server, trainer, absl::GetFlag(FLAGS_format), std::cout);
}

absl::Status Train(const Operands& operands) {
  ASSIGN_OR_RETURN(const dtfcn::client::ConnectOptions trainer, ConnectOptionsFor(absl::GetFlag(FLAGS_trainer)));
  dtfcn::cli::RemoteTrainOptions options;
  *options.spec.mutable_architecture() = dtfcn::ArchitectureFromFlags();
  *options.spec.mutable_training() = dtfcn::TrainingFromFlags();  // threads: the trainer's budget decides
  options.spec.set_dataset(absl::GetFlag(FLAGS_data));
  options.spec.set_model_name(absl::GetFlag(FLAGS_model));
  options.spec.set_body(dtfcn::BodyFromFlags());
  options.spec.set_init_from(dtfcn::InitFromFlag());
  dtfcn::v1::PublishPolicy::Mode mode;
  if (!dtfcn::v1::PublishPolicy::Mode_Parse(absl::AsciiStrToUpper(absl::GetFlag(FLAGS_publish)), &mode)) {
    return dtfcn::cli::UsageError("--publish must be never, always or if_better");
  }
  options.spec.mutable_publish()->set_mode(mode);
  options.spec.mutable_publish()->set_min_accuracy(absl::GetFlag(FLAGS_min_accuracy));
  options.spec.mutable_publish()->set_min_improvement(absl::GetFlag(FLAGS_min_improvement));
  options.watch = absl::GetFlag(FLAGS_watch);
  options.state = absl::GetFlag(FLAGS_state);
  options.format = absl::GetFlag(FLAGS_format);
  return dtfcn::cli::RunRemoteTrain(trainer, operands, options, std::cout);
}

// `flags` and the TLS and token flags of every command that talks to a service.
std::vector<const char*> WithConnectFlags(std::vector<const char*> flags) {
  flags.insert(flags.end(), {"tls_ca", "tls_cert", "tls_key", "token_file"});
  return flags;
}

struct Command {
  const char* name;
  const char* synopsis;  // after "dtfcn NAME"
  const char* summary;
  std::vector<const char*> flags;  // the ones it reads, for `dtfcn NAME --help`
  absl::Status (*run)(const Operands& operands);
};

const std::vector<Command>& Commands() {
  static const auto* commands = new std::vector<Command>{
      {"synth", "--out DIR [--sequences N] [--seed S] [--fps HZ] [--template_bvh FILE]",
       "generate a synthetic labelled dataset (BVH + segments + manifest.json)",
       {"out", "sequences", "seed", "fps", "min_frames", "max_frames", "template_bvh", "motions", "without", "stance_knee"}, Synth},
      {"segment", "FILE.bvh|FILE.c3d|FILE.amc... [--server HOST:PORT] [--model NAME] [--format table|json|csv] [--probabilities]",
       "segment recordings through a running dtfcn-server; a file that fails is reported and the others go on",
       WithConnectFlags({"server", "model", "version", "format", "probabilities", "skeleton_map", "no_unknown", "asf"}),
       Segment},
      {"inspect", "FILE.bvh|FILE.c3d|FILE.amc... [--allow_truncated] [--skeleton_map MAP] [--write_map FILE]",
       "print skeleton or markers, frame count, rate (and C3D events and gaps) of motion files, and the skeleton "
       "map each is read with",
       {"allow_truncated", "skeleton_map", "write_map", "asf"}, Inspect},
      {"maps", "[NAME...]", "the built-in skeleton maps onto the canonical body; with NAME, that map as a file", {},
       Maps},
      {"dataset", "DIR", "validate a dataset folder and print its label statistics", {}, DatasetSummary},
      {"train", "submit|watch JOB|list|cancel JOB [--trainer HOST:PORT] ...",
       "cross-validation jobs on a running dtfcn-trainer: submit --data NAME --model NAME [--arch A] [--folds 7] "
       "[--epochs 100] [--body canonical] [--lookahead_seconds S] [--publish P] [--watch]; list [--state S]",
       WithConnectFlags({"trainer", "format", "data", "model", "arch", "body", "channels", "kernel_width", "layers", "dropout",
                         "bidirectional", "lookahead_seconds", "lookahead_frames", "folds", "epochs", "batch_size",
                         "lr", "weight_decay", "seed", "label_noise", "smoothing", "max_grad_norm",
                         "upper_body_dropout", "provisional_delays", "publish", "min_accuracy", "min_improvement", "watch", "state"}),
       Train},
      {"stream", "FILE.bvh|FILE.c3d|FILE.amc... [--rate HZ] [--chunk_frames N] [--server HOST:PORT]",
       "replay a recording as a live capture session (several: one capture of several performers); segments as "
       "they close, label delay",
       WithConnectFlags({"server", "model", "version", "rate", "chunk_frames", "reconnect_seconds", "skeleton_map",
                         "no_unknown", "asf"}),
       Stream},
      {"ingest", "DIR --out FILE.jsonl|FILE.sqlite [--jobs 4] [--server HOST:PORT]",
       "segment every BVH, C3D and AMC file under DIR into JSON lines or SQLite; resumable, failures listed at the end",
       WithConnectFlags({"out", "jobs", "server", "model", "reconnect_seconds", "skeleton_map", "no_unknown", "asf"}), Ingest},
      {"render", "FILE.bvh|FILE.c3d|FILE.amc -o take.png [--labels FILE.segments|events] [--model NAME --server HOST:PORT]",
       "the take as an RGB motion image with true / predicted label bars and a legend (Fig. 4)",
       WithConnectFlags({"o", "out", "labels", "model", "server", "skeleton_map", "asf"}), Render},
      {"view", "FILE.bvh|FILE.c3d|FILE.amc...|FOLDER|DB.sqlite --out DIR [--model NAME] [--labels FILE] [--server HOST:PORT]",
       "a self-contained HTML page per take: the take in 3-D, played, over its labels, confidence, unknown runs "
       "and true labels; an index page of a folder or an ingested database",
       WithConnectFlags({"out", "labels", "model", "server", "skeleton_map", "asf"}), View},
      {"models", "[NAME] [--server HOST:PORT] [--format table|json|csv]", "models and versions, or one model card",
       WithConnectFlags({"server", "format"}), Models},
      {"health", "[--server HOST:PORT] [--trainer HOST:PORT] [--format table|json|csv]",
       "health of both services; exit 3 unless both are SERVING", WithConnectFlags({"server", "trainer", "format"}),
       Health},
      {"schema", "", "the JSON Schema of every --format json record (and of ingest's lines)", {}, Schema},
  };
  return *commands;
}

const Command* FindCommand(const std::string& name) {
  for (const Command& c : Commands()) {
    if (name == c.name) return &c;
  }
  return nullptr;
}

std::string Usage() {
  std::string out = "dtfcn: motion-capture segmentation tool.\n\nCommands:\n";
  for (const Command& c : Commands()) absl::StrAppend(&out, "  ", c.name, " ", c.synopsis, "\n        ", c.summary, "\n");
  absl::StrAppend(&out, "\nLocal training and evaluation: dtfcn-trainer train|eval (dtfcn-trainer --help).\n",
                  "'dtfcn COMMAND --help' prints a command's flags; 'dtfcn --help' every flag.\n\n",
                  dtfcn::cli::kExitCodesHelp);
  return out;
}

// `dtfcn COMMAND --help`: the command's synopsis and its flags with their defaults.
std::string CommandHelp(const Command& c) {
  std::string out = absl::StrCat("usage: dtfcn ", c.name, " ", c.synopsis, "\n  ", c.summary, "\n");
  if (!c.flags.empty()) absl::StrAppend(&out, "\nflags:\n");
  for (const char* name : c.flags) {
    const absl::CommandLineFlag* flag = absl::FindCommandLineFlag(name);  // never null: main checks
    absl::StrAppend(&out, "  --", name, " (default ", flag->DefaultValue().empty() ? "\"\"" : flag->DefaultValue(),
                    ")\n      ", flag->Help(), "\n");
  }
  return out;
}

// A flag a command's entry names that no flag definition has: a misspelt
// name would leave a flag out of that command's help without a word.
std::optional<std::string> UndefinedCommandFlag() {
  for (const Command& c : Commands()) {
    for (const char* name : c.flags) {
      if (absl::FindCommandLineFlag(name) == nullptr) return absl::StrCat("dtfcn ", c.name, " lists --", name);
    }
  }
  return std::nullopt;
}

// The command a `--help` among the arguments asks about, or null.
const Command* HelpRequested(int argc, char** argv) {
  if (argc < 3) return nullptr;
  const Command* command = FindCommand(argv[1]);
  for (int i = 2; command != nullptr && i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") return command;
  }
  return nullptr;
}

int Fail(const absl::Status& status) {
  std::cerr << "dtfcn: " << status.message() << "\n";
  return dtfcn::cli::ExitCodeOf(status);
}

// absl::ParseCommandLine exits with 1 on a flag it does not know or cannot
// parse; dtfcn promises 2 for a usage error, so the flags are checked first.
std::optional<std::string> FlagError(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    absl::string_view arg = argv[i];
    if (arg == "--") break;  // operands only from here
    if (arg.size() < 2 || arg[0] != '-') continue;
    if (!absl::ConsumePrefix(&arg, "--")) arg.remove_prefix(1);
    absl::string_view name = arg, value;
    const size_t eq = arg.find('=');
    const bool has_value = eq != absl::string_view::npos;
    if (has_value) name = arg.substr(0, eq), value = arg.substr(eq + 1);
    // absl's flags that read files or the environment: ParseCommandLine handles them.
    if (name == "flagfile" || name == "fromenv" || name == "tryfromenv" || name == "undefok") {
      i += has_value ? 0 : 1;
      continue;
    }
    absl::CommandLineFlag* flag = absl::FindCommandLineFlag(name);
    if (flag == nullptr) {
      // absl's usage flags, when not ours (dtfcn's --version is the model version).
      if (name == "help" || name == "helpfull" || name == "helpshort" || name == "helppackage" ||
          name == "version" || name == "only_check_args") {
        continue;
      }
      if (name == "helpon" || name == "helpmatch") {
        i += has_value ? 0 : 1;
        continue;
      }
      absl::string_view negated = name;  // --noflag of a bool
      if (!has_value && absl::ConsumePrefix(&negated, "no")) {
        const absl::CommandLineFlag* bool_flag = absl::FindCommandLineFlag(negated);
        if (bool_flag != nullptr && bool_flag->IsOfType<bool>()) continue;
      }
      return absl::StrCat("unknown flag --", name);
    }
    if (flag->IsOfType<bool>() && !has_value) continue;
    if (!has_value) {
      if (i + 1 >= argc) return absl::StrCat("--", name, " needs a value");
      value = argv[++i];
    }
    // Sets the flag; ParseCommandLine sets it again to the same value.
    std::string error;
    if (!flag->ParseFrom(value, &error)) {
      return absl::StrCat("--", name, "=", value, ": ", error);
    }
  }
  return std::nullopt;
}

}  // namespace

int main(int argc, char** argv) {
  if (const std::optional<std::string> bad = UndefinedCommandFlag()) {
    std::cerr << "dtfcn: internal error: " << *bad << ", which is no flag of this binary\n";
    return dtfcn::cli::kExitFailed;
  }
  // Before any flag parsing: a command's help, and the moved commands (they take dtfcn-trainer's flags).
  if (const Command* command = HelpRequested(argc, argv)) {
    std::cout << CommandHelp(*command);
    return 0;
  }
  if (dtfcn::cli::IsMovedTrainerCommand(argc, argv)) return dtfcn::cli::RunMovedTrainerCommand(argc, argv);
  // --help lists the flags of these files (absl matches the file name to the binary's otherwise).
  absl::SetFlagsUsageConfig({.contains_help_flags = [](absl::string_view file) {
    return absl::EndsWith(file, "client/cli/main.cc") || absl::EndsWith(file, dtfcn::kTrainFlagsFile);
  }});
  const std::string usage = Usage();
  absl::SetProgramUsageMessage(usage);
  if (const std::optional<std::string> error = FlagError(argc, argv)) {
    std::cerr << "dtfcn: " << *error << " (dtfcn --help lists the flags)\n";
    return dtfcn::cli::kExitUsage;
  }
  CommandLine() = absl::StrJoin(argv, argv + argc, " ");
  // absl::ParseCommandLine, except that --help and the other usage flags exit
  // with 0 (absl's own exit code for them is 1, which dtfcn keeps for failures).
  namespace fi = absl::flags_internal;
  std::vector<char*> args = fi::ParseCommandLineImpl(argc, argv, fi::ArgvListAction::kRemoveParsedArgs,
                                                     fi::UsageFlagsAction::kIgnoreUsage,
                                                     fi::OnUndefinedFlag::kAbortIfUndefined);
  if (fi::HandleUsageFlags(std::cout, usage) >= 0) return dtfcn::cli::kExitOk;
  if (args.size() < 2) {
    std::cerr << usage << "\n";
    return dtfcn::cli::kExitUsage;
  }
  const Command* command = FindCommand(args[1]);
  if (command == nullptr) {
    std::cerr << "dtfcn: unknown command '" << args[1] << "'\n\n" << usage << "\n";
    return dtfcn::cli::kExitUsage;
  }
  const absl::Status status = command->run(Operands(args.begin() + 2, args.end()));
  return status.ok() ? 0 : Fail(status);
}
