// dtfcn: the command-line tool.
//
//   dtfcn synth --out DIR [--sequences 70] [--seed 1] [--fps 60] [--template FILE.bvh]
//   dtfcn inspect FILE.bvh...
//   dtfcn dataset DIR
#include <iostream>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/strings/str_join.h"
#include "client/cli/data_commands.h"

ABSL_FLAG(std::string, out, "", "synth: output dataset folder");
ABSL_FLAG(int, sequences, 70, "synth: number of sequences");
ABSL_FLAG(uint64_t, seed, 1, "synth: random seed (same seed, same data)");
ABSL_FLAG(double, fps, 60.0, "synth: frame rate of the generated recordings");
ABSL_FLAG(int64_t, min_frames, 600, "synth: shortest sequence, in frames");
ABSL_FLAG(int64_t, max_frames, 1500, "synth: longest sequence, in frames");
ABSL_FLAG(std::string, template_bvh, "",
          "synth: animate the hierarchy of this BVH file instead of the CMU skeleton");

namespace {

constexpr char kUsage[] = R"(dtfcn: motion-capture segmentation tool.

Commands:
  synth --out DIR [--sequences N] [--seed S] [--fps HZ] [--template_bvh FILE]
        generate a synthetic labelled dataset (BVH + segments + manifest.json)
  inspect FILE.bvh...   print skeleton, frame count and rate of BVH files
  dataset DIR           validate a dataset folder and print its label statistics

Run 'dtfcn --help' for every flag.)";

int Fail(const absl::Status& status) {
  std::cerr << "dtfcn: " << status.message() << "\n";
  return status.code() == absl::StatusCode::kInvalidArgument ? 2 : 1;
}

}  // namespace

int main(int argc, char** argv) {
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
