// dtfcn: the command-line tool.
//
//   dtfcn synth --out DIR [--sequences 70] [--seed 1] [--fps 60] [--template FILE.bvh]
//   dtfcn inspect FILE.bvh...
//   dtfcn dataset DIR
//   dtfcn train --data DIR [--arch dtfcn] [--folds 7] [--epochs 100] [--out REPO/NAME]
//   dtfcn eval --model PKG --data DIR
//   dtfcn segment|stream|ingest|render|models|health ... [--server HOST:PORT]
//   dtfcn train submit|watch|list|cancel ... [--trainer HOST:PORT]
//
// Flags live here only; the commands are functions in the other files of
// this folder, over model/ (offline) or client/lib (against the services).
#include <unistd.h>

#include <iostream>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_join.h"
#include "absl/strings/strip.h"
#include "client/cli/data_commands.h"
#include "client/cli/ingest_command.h"
#include "client/cli/render_command.h"
#include "client/cli/segment_command.h"
#include "client/cli/service_commands.h"
#include "client/cli/stream_command.h"
#include "client/cli/train_commands.h"
#include "model/util/file_util.h"

ABSL_FLAG(std::string, out, "",
          "synth: output dataset folder; train: model folder REPO/NAME to publish to; ingest: JSON-lines file");
ABSL_FLAG(int, sequences, 70, "synth: number of sequences");
ABSL_FLAG(uint64_t, seed, 1, "synth: random seed (same seed, same data)");
ABSL_FLAG(double, fps, 60.0, "synth: frame rate of the generated recordings");
ABSL_FLAG(int64_t, min_frames, 600, "synth: shortest sequence, in frames");
ABSL_FLAG(int64_t, max_frames, 1500, "synth: longest sequence, in frames");
ABSL_FLAG(std::string, template_bvh, "",
          "synth: animate the hierarchy of this BVH file instead of the CMU skeleton");

ABSL_FLAG(std::string, data, "", "train/eval: dataset folder (manifest.json + BVH + labels)");
ABSL_FLAG(std::string, arch, "dtfcn", "train: dtfcn, ed_tcn, wavenet, tdnn or lstm");
ABSL_FLAG(int, folds, 7, "train: cross-validation folds (contiguous blocks of sequences)");
ABSL_FLAG(int, epochs, 100, "train: epochs per fold");
ABSL_FLAG(int, batch_size, 4, "train: sequences per batch (padded and masked)");
ABSL_FLAG(double, lr, 1e-3, "train: Adam learning rate");
ABSL_FLAG(double, weight_decay, 0.0, "train: Adam weight decay");
ABSL_FLAG(int, channels, 0, "train: hidden channels (0 = the architecture's default)");
ABSL_FLAG(int, kernel_width, 0, "train: temporal kernel width w (0 = default; dtfcn 2..5)");
ABSL_FLAG(int, layers, 0, "train: dilated / recurrent layers (0 = default)");
ABSL_FLAG(double, dropout, 0.0, "train: dropout probability of hidden layers");
ABSL_FLAG(bool, bidirectional, false, "train: bidirectional LSTM");
ABSL_FLAG(double, label_noise, 0.0, "train: fraction of training labels corrupted (0..1)");
ABSL_FLAG(std::string, noise_kind, "flip", "train: label noise kind, flip or jitter");
ABSL_FLAG(double, smoothing, 0.0, "train: weight of the temporal smoothing loss (MS-TCN uses 0.15)");
ABSL_FLAG(std::string, body_frame, "body", "train: normalisation frame, body or root");
ABSL_FLAG(double, train_fps, 0.0, "train: frame rate to train at (0 = the dataset's)");
ABSL_FLAG(double, max_grad_norm, 0.0, "train: clip gradients to this L2 norm (0 = default 1.0, negative = off)");
ABSL_FLAG(int, fold, 0, "train: run only this fold (1-based) and print its result; 0 = all folds");
ABSL_FLAG(int, threads, 2, "train/eval: intra-op threads");
ABSL_FLAG(bool, final_fit, false, "train: also fit on all data (implied by --out)");
ABSL_FLAG(std::string, checkpoint_dir, "", "train: per-fold checkpoints; a rerun resumes from them");
ABSL_FLAG(std::string, results, "", "train: write the cross-validation results as JSON here");
ABSL_FLAG(bool, quiet, false, "train: print only the last epoch of each fold");
ABSL_FLAG(std::string, model, "", "eval: model package folder (REPO/NAME/VERSION); segment: model name");
ABSL_FLAG(std::string, server, "127.0.0.1:8500", "segment: dtfcn-server address");
ABSL_FLAG(int64_t, version, 0, "segment: model version (0 = the latest)");
ABSL_FLAG(std::string, format, "table", "segment: table, json or csv");
ABSL_FLAG(double, rate, -1, "stream: frames sent per second (-1 = the file's rate, 0 = as fast as possible)");
ABSL_FLAG(std::string, labels, "", "render: .segments or .frames file of the take's true labels");
ABSL_FLAG(std::string, o, "", "render: output PNG (same as --out)");
ABSL_FLAG(int, jobs, 4, "ingest: files segmented at once");
ABSL_FLAG(int, chunk_frames, 1, "stream: frames per message");
ABSL_FLAG(double, reconnect_seconds, 30,
          "stream, ingest: how long to keep reconnecting to a server that went away (restart, drain)");
ABSL_FLAG(bool, probabilities, false, "segment: with --format json, also per-frame label probabilities");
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

constexpr char kUsage[] = R"(dtfcn: motion-capture segmentation tool.

Commands:
  synth --out DIR [--sequences N] [--seed S] [--fps HZ] [--template_bvh FILE]
        generate a synthetic labelled dataset (BVH + segments + manifest.json)
  segment FILE.bvh... [--server HOST:PORT] [--model NAME] [--format table|json|csv] [--probabilities]
        segment recordings through a running dtfcn-server
  inspect FILE.bvh...   print skeleton, frame count and rate of BVH files
  dataset DIR           validate a dataset folder and print its label statistics
  train --data DIR [--arch A] [--folds 7] [--epochs 100] [--out REPO/NAME]
        k-fold cross-validation here; prints progress and the CV table, publishes a package
  train submit --data NAME --model NAME [--arch A] [--folds 7] [--epochs 100] [--publish P] [--watch]
  train watch JOB | list [--state S] | cancel JOB   [--trainer HOST:PORT]
        cross-validation jobs on a running dtfcn-trainer
  stream FILE.bvh [--rate HZ] [--chunk_frames N] [--server HOST:PORT]
        replay a recording as a live capture session; segments as they close, label delay
  ingest DIR --out FILE.jsonl [--jobs 4] [--server HOST:PORT]
        segment every BVH under DIR into JSON lines; resumable, failures listed at the end
  render FILE.bvh -o take.png [--labels FILE.segments] [--model NAME --server HOST:PORT]
        the take as an RGB motion image with true / predicted label bars and a legend (Fig. 4)
  models [NAME] [--server HOST:PORT]   models and versions, or one model card
  health [--server HOST:PORT] [--trainer HOST:PORT]   health of both services
  eval --model REPO/NAME/VERSION --data DIR
        frame accuracy, edit score, F1@{10,25,50} and confusion matrix

Run 'dtfcn --help' for every flag.)";

// Architecture and training parameters from the flags (local train and train submit).
dtfcn::TrainOptions TrainOptionsFromFlags() {
  dtfcn::TrainOptions t;
  t.architecture.set_name(absl::GetFlag(FLAGS_arch));
  t.architecture.set_channels(absl::GetFlag(FLAGS_channels));
  t.architecture.set_kernel_width(absl::GetFlag(FLAGS_kernel_width));
  t.architecture.set_num_layers(absl::GetFlag(FLAGS_layers));
  t.architecture.set_dropout(static_cast<float>(absl::GetFlag(FLAGS_dropout)));
  t.architecture.set_bidirectional(absl::GetFlag(FLAGS_bidirectional));
  t.training.set_folds(absl::GetFlag(FLAGS_folds));
  t.training.set_epochs(absl::GetFlag(FLAGS_epochs));
  t.training.set_batch_size(absl::GetFlag(FLAGS_batch_size));
  t.training.set_learning_rate(static_cast<float>(absl::GetFlag(FLAGS_lr)));
  t.training.set_weight_decay(static_cast<float>(absl::GetFlag(FLAGS_weight_decay)));
  t.training.set_seed(absl::GetFlag(FLAGS_seed));
  t.training.set_label_noise(static_cast<float>(absl::GetFlag(FLAGS_label_noise)));
  t.training.set_smoothing_weight(static_cast<float>(absl::GetFlag(FLAGS_smoothing)));
  t.training.set_threads(absl::GetFlag(FLAGS_threads));
  t.training.set_max_grad_norm(static_cast<float>(absl::GetFlag(FLAGS_max_grad_norm)));
  t.training.set_final_fit(absl::GetFlag(FLAGS_final_fit));
  t.frame_rate = absl::GetFlag(FLAGS_train_fps);
  t.checkpoint_dir = absl::GetFlag(FLAGS_checkpoint_dir);
  return t;
}

absl::StatusOr<dtfcn::client::ConnectOptions> ConnectOptionsFor(const std::string& target) {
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
absl::Status RunOnOne(const std::vector<std::string>& operands, const char* usage, Options options, Run run) {
  if (operands.size() != 1) return absl::InvalidArgumentError(usage);
  if (absl::Status s = SetServer(&options); !s.ok()) return s;
  return run(operands[0], options, std::cout);
}

absl::Status RunServiceCommand(const std::string& command, const std::vector<std::string>& operands) {
  auto server = ConnectOptionsFor(absl::GetFlag(FLAGS_server));
  if (!server.ok()) return server.status();
  auto trainer = ConnectOptionsFor(absl::GetFlag(FLAGS_trainer));
  if (!trainer.ok()) return trainer.status();
  if (command == "models") return dtfcn::cli::RunModels(*server, operands, std::cout);
  if (command == "health") return dtfcn::cli::RunHealth(*server, *trainer, std::cout);
  dtfcn::cli::RemoteTrainOptions options;
  const dtfcn::TrainOptions t = TrainOptionsFromFlags();
  *options.spec.mutable_architecture() = t.architecture;
  *options.spec.mutable_training() = t.training;
  options.spec.mutable_training()->clear_threads();  // the trainer's budget decides
  options.spec.set_dataset(absl::GetFlag(FLAGS_data));
  options.spec.set_model_name(absl::GetFlag(FLAGS_model));
  const std::string publish = absl::GetFlag(FLAGS_publish);
  dtfcn::v1::PublishPolicy::Mode mode;
  if (!dtfcn::v1::PublishPolicy::Mode_Parse(absl::AsciiStrToUpper(publish), &mode)) {
    return absl::InvalidArgumentError("--publish must be never, always or if_better");
  }
  options.spec.mutable_publish()->set_mode(mode);
  options.spec.mutable_publish()->set_min_accuracy(absl::GetFlag(FLAGS_min_accuracy));
  options.spec.mutable_publish()->set_min_improvement(absl::GetFlag(FLAGS_min_improvement));
  options.watch = absl::GetFlag(FLAGS_watch);
  options.state = absl::GetFlag(FLAGS_state);
  return dtfcn::cli::RunRemoteTrain(*trainer, operands, options, std::cout);
}

int Fail(const absl::Status& status) {
  std::cerr << "dtfcn: " << status.message() << "\n";
  return status.code() == absl::StatusCode::kInvalidArgument ? 2 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  // --help lists the flags of this file (absl matches the file name to the binary's otherwise).
  absl::SetFlagsUsageConfig({.contains_help_flags = [](absl::string_view file) {
    return absl::EndsWith(file, "client/cli/main.cc");
  }});
  absl::SetProgramUsageMessage(kUsage);
  std::vector<char*> args = absl::ParseCommandLine(argc, argv);
  if (args.size() < 2) {
    std::cerr << kUsage << "\n";
    return 2;
  }
  const std::string command = args[1];
  std::vector<std::string> operands(args.begin() + 2, args.end());
  absl::Status status;
  if (command == "synth") {
    dtfcn::cli::SynthCommandOptions options;
    options.out_dir = absl::GetFlag(FLAGS_out);
    options.synth.num_sequences = absl::GetFlag(FLAGS_sequences);
    options.synth.seed = absl::GetFlag(FLAGS_seed);
    options.synth.frame_rate = absl::GetFlag(FLAGS_fps);
    options.synth.min_frames = absl::GetFlag(FLAGS_min_frames);
    options.synth.max_frames = absl::GetFlag(FLAGS_max_frames);
    options.template_bvh = absl::GetFlag(FLAGS_template_bvh);
    options.command_line = absl::StrJoin(argv, argv + argc, " ");
    status = dtfcn::cli::RunSynth(options, std::cout);
  } else if (command == "train" && dtfcn::cli::IsRemoteTrainCommand(operands)) {
    status = RunServiceCommand(command, operands);
  } else if (command == "models" || command == "health") {
    status = RunServiceCommand(command, operands);
  } else if (command == "train") {
    dtfcn::cli::TrainCommandOptions options;
    options.data_dir = absl::GetFlag(FLAGS_data);
    options.publish_dir = absl::GetFlag(FLAGS_out);
    options.results_json = absl::GetFlag(FLAGS_results);
    options.quiet_epochs = absl::GetFlag(FLAGS_quiet);
    options.train = TrainOptionsFromFlags();
    auto& t = options.train;
    options.only_fold = absl::GetFlag(FLAGS_fold);
    const std::string noise = absl::GetFlag(FLAGS_noise_kind);
    const std::string frame = absl::GetFlag(FLAGS_body_frame);
    if (noise != "flip" && noise != "jitter") {
      status = absl::InvalidArgumentError("--noise_kind must be flip or jitter");
    } else if (frame != "body" && frame != "root") {
      status = absl::InvalidArgumentError("--body_frame must be body or root");
    } else {
      t.noise_kind = noise == "flip" ? dtfcn::LabelNoise::kFrameFlips : dtfcn::LabelNoise::kBoundaryJitter;
      t.body_frame = frame == "body" ? dtfcn::BodyFrame::kBodyFrame : dtfcn::BodyFrame::kRootRelative;
      status = dtfcn::cli::RunTrain(options, std::cout);
    }
  } else if (command == "eval") {
    status = dtfcn::cli::RunEval(absl::GetFlag(FLAGS_model), absl::GetFlag(FLAGS_data), std::cout);
  } else if (command == "segment") {
    dtfcn::cli::SegmentCommandOptions options;
    options.model = absl::GetFlag(FLAGS_model);
    options.version = absl::GetFlag(FLAGS_version);
    options.format = absl::GetFlag(FLAGS_format);
    options.probabilities = absl::GetFlag(FLAGS_probabilities);
    status = SetServer(&options);
    if (status.ok()) status = dtfcn::cli::RunSegment(operands, options, std::cout);
  } else if (command == "ingest") {
    dtfcn::cli::IngestCommandOptions options;
    options.model = absl::GetFlag(FLAGS_model);
    options.out_path = absl::GetFlag(FLAGS_out);
    options.jobs = absl::GetFlag(FLAGS_jobs);
    options.progress_bar = ::isatty(STDOUT_FILENO);
    options.reconnect_seconds = absl::GetFlag(FLAGS_reconnect_seconds);
    status = RunOnOne(operands, "usage: dtfcn ingest DIR --out FILE.jsonl [--jobs N] [--server HOST:PORT]",
                      options, dtfcn::cli::RunIngest);
  } else if (command == "render") {
    dtfcn::cli::RenderCommandOptions options;
    options.out_path = absl::GetFlag(FLAGS_o).empty() ? absl::GetFlag(FLAGS_out) : absl::GetFlag(FLAGS_o);
    options.labels_path = absl::GetFlag(FLAGS_labels);
    options.model = absl::GetFlag(FLAGS_model);
    status = RunOnOne(operands, "usage: dtfcn render FILE.bvh -o take.png [--labels L] [--model M]",
                      options, dtfcn::cli::RunRender);
  } else if (command == "stream") {
    dtfcn::cli::StreamCommandOptions options;
    options.model = absl::GetFlag(FLAGS_model);
    options.version = absl::GetFlag(FLAGS_version);
    options.rate = absl::GetFlag(FLAGS_rate);
    options.chunk_frames = absl::GetFlag(FLAGS_chunk_frames);
    options.reconnect_seconds = absl::GetFlag(FLAGS_reconnect_seconds);
    status = RunOnOne(operands, "usage: dtfcn stream FILE.bvh [--rate HZ] [--server HOST:PORT]",
                      options, dtfcn::cli::RunStream);
  } else if (command == "inspect") {
    status = dtfcn::cli::RunInspect(operands, std::cout);
  } else if (command == "dataset") {
    if (operands.size() != 1) {
      status = absl::InvalidArgumentError("usage: dtfcn dataset DIR");
    } else {
      status = dtfcn::cli::RunDatasetSummary(operands[0], std::cout);
    }
  } else {
    std::cerr << "dtfcn: unknown command '" << command << "'\n\n" << kUsage << "\n";
    return 2;
  }
  return status.ok() ? 0 : Fail(status);
}
