#include "client/cli/service_commands.h"

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "client/cli/exit_code.h"
#include "client/cli/output_format.h"
#include "client/cli/proto_json.h"
#include "dtfcn/v1/records.pb.h"
#include "model/eval/metrics.h"
#include "model/util/status_macros.h"

namespace dtfcn::cli {
namespace {

std::string Progress(const v1::Job& job) {
  const v1::JobProgress& p = job.progress();
  if (job.state() != v1::Job::RUNNING) return "";
  const std::string fold = p.fold() >= p.folds() ? "final" : absl::StrFormat("%d/%d", p.fold() + 1, p.folds());
  return absl::StrFormat("fold %s epoch %d/%d, ETA %.0f s", fold, p.epoch(), p.epochs(), p.eta_seconds());
}

absl::Status Watch(const client::TrainerClient& trainer, const std::string& id, bool json, std::ostream& out) {
  absl::StatusOr<v1::Job> watched = trainer.Watch(id, [&](const v1::JobEvent& e) {
    if (json) {
      out << ToJson(e) << "\n";
    } else if (!e.message().empty()) {
      out << e.message() << "\n";
    }
    out.flush();  // a follower (jq, a log shipper) sees each event as it happens
  });
  if (absl::IsUnavailable(watched.status())) {  // the trainer stopped or went away: the job is not lost
    return absl::UnavailableError(absl::StrCat("job ", id, ": ", watched.status().message(),
                                               "; follow it again with: dtfcn train watch ", id));
  }
  ASSIGN_OR_RETURN(v1::Job job, std::move(watched));
  if (!json && job.cross_validation().folds_size() > 0) out << "\n" << FormatCrossValidation(job.cross_validation());
  switch (job.state()) {
    case v1::Job::SUCCEEDED:
      if (json) return absl::OkStatus();  // the last event holds the job's end
      out << (job.published() ? absl::StrFormat("published %s version %d: %s\n", job.spec().model_name(),
                                                job.published_version(), job.publish_reason())
                              : absl::StrCat("not published: ", job.publish_reason(), "\n"));
      return absl::OkStatus();
    case v1::Job::CANCELLED:
      return absl::CancelledError(absl::StrCat("job ", id, " was cancelled"));
    default:
      return absl::InternalError(absl::StrCat("job ", id, " failed: ", job.error()));
  }
}

void PrintJobsCsv(const std::vector<v1::Job>& jobs, std::ostream& out) {
  out << "job,state,dataset,model,architecture,test_frame_accuracy,published_version,created_at,finished_at,error\n";
  for (const v1::Job& j : jobs) {
    const std::string acc = j.cross_validation().folds_size() > 0
                                ? absl::StrFormat("%.4f", j.cross_validation().mean_test().frame_accuracy())
                                : "";
    out << absl::StrJoin({CsvField(j.id()), std::string(v1::Job::State_Name(j.state())), CsvField(j.spec().dataset()),
                          CsvField(j.spec().model_name()), CsvField(j.spec().architecture().name()), acc,
                          absl::StrCat(j.published_version()), CsvField(j.created_at()), CsvField(j.finished_at()),
                          CsvField(j.error())},
                         ",")
        << "\n";
  }
}

void PrintJobsTable(const std::vector<v1::Job>& jobs, std::ostream& out) {
  out << absl::StreamFormat("%-28s %-10s %-14s %-8s %9s  %s\n", "job", "state", "dataset", "arch", "test acc",
                            "progress / publication");
  for (const v1::Job& j : jobs) {
    const std::string acc = j.cross_validation().folds_size() > 0
                                ? absl::StrFormat("%.2f%%", j.cross_validation().mean_test().frame_accuracy())
                                : "-";
    const std::string note = j.state() == v1::Job::RUNNING ? Progress(j)
                             : j.published()               ? absl::StrCat("published version ", j.published_version())
                                                           : j.error();
    out << absl::StreamFormat("%-28s %-10s %-14s %-8s %9s  %s\n", j.id(), v1::Job::State_Name(j.state()),
                              j.spec().dataset(), j.spec().architecture().name(), acc, note);
  }
}

}  // namespace

absl::Status RunModels(const client::ConnectOptions& server, const std::vector<std::string>& operands,
                       const std::string& format, std::ostream& out) {
  if (operands.size() > 1) return UsageError("usage: dtfcn models [NAME] [--format table|json|csv]");
  RETURN_IF_ERROR(CheckFormat(format, /*csv=*/operands.empty(), operands.empty() ? "models" : "a model card"));
  ASSIGN_OR_RETURN(client::SegmenterClient c, client::SegmenterClient::Create(server));
  if (operands.empty()) {
    ASSIGN_OR_RETURN(v1::ListModelsResponse list, c.ListModels());
    if (format == "json") {
      out << ToJson(list) << "\n";
      return absl::OkStatus();
    }
    if (format == "csv") {
      out << "model,version,state,reason\n";
      for (const v1::ModelStatus& m : list.models()) {
        for (const v1::ModelVersionStatus& v : m.versions()) {
          out << CsvField(m.name()) << "," << v.version() << "," << v1::ModelVersionStatus::State_Name(v.state()) << ","
              << CsvField(v.reason()) << "\n";
        }
      }
      return absl::OkStatus();
    }
    if (list.models().empty()) out << "no models (the repository is empty or still loading)\n";
    for (const v1::ModelStatus& m : list.models()) {
      out << m.name() << "\n";
      for (const v1::ModelVersionStatus& v : m.versions()) {
        out << absl::StreamFormat("  version %-4d %-10s %s\n", v.version(), v1::ModelVersionStatus::State_Name(v.state()),
                                  v.reason());
      }
    }
    return absl::OkStatus();
  }
  ASSIGN_OR_RETURN(v1::ModelCard card, c.GetModel(operands[0], 0));
  if (format == "json") {
    out << ToJson(card) << "\n";
    return absl::OkStatus();
  }
  const v1::ArchitectureConfig& a = card.architecture();
  out << absl::StreamFormat("%s version %d (parent %d), created %s\n", card.model_name(), card.version(),
                            card.parent_version(), card.created_at());
  out << absl::StreamFormat("architecture %s: kernel width %d, %d channels, %d layers, %d parameters\n", a.name(),
                            a.kernel_width(), a.channels(), a.num_layers(), a.parameter_count());
  out << absl::StreamFormat("%d joints at %.2f Hz, receptive field %d frames, lookahead %d frames (%.3f s%s)\n",
                            card.joint_names_size(), card.frame_rate(), a.receptive_field_frames(), a.lookahead_frames(),
                            card.frame_rate() > 0 ? static_cast<double>(a.lookahead_frames()) / card.frame_rate() : 0.0,
                            a.has_max_lookahead_frames()
                                ? absl::StrFormat(", budget %d frames", a.max_lookahead_frames())
                                : std::string(", no budget: half the receptive field"));
  out << "labels: " << absl::StrJoin(card.label_names(), ", ") << "\n";
  if (!card.job_id().empty()) out << "trained by job " << card.job_id() << "\n";
  if (!card.dataset_fingerprint().empty()) out << "dataset sha256 " << card.dataset_fingerprint() << "\n";
  if (card.cross_validation().folds_size() > 0) out << "\n" << FormatCrossValidation(card.cross_validation());
  return absl::OkStatus();
}

absl::Status RunHealth(const client::ConnectOptions& server, const client::ConnectOptions& trainer,
                       const std::string& format, std::ostream& out) {
  RETURN_IF_ERROR(CheckFormat(format, /*csv=*/true, "health"));
  v1::HealthReport report;
  bool all_serving = true;
  for (const auto& [name, options, service] :
       {std::tuple{"dtfcn-server", server, "dtfcn.v1.Segmenter"}, std::tuple{"dtfcn-trainer", trainer, "dtfcn.v1.Trainer"}}) {
    absl::StatusOr<std::string> status = client::CheckHealth(options, service);
    v1::ServiceHealth* health = report.add_services();
    health->set_name(name);
    health->set_target(options.target);
    health->set_status(status.ok() ? *status : "UNREACHABLE");
    if (!status.ok()) health->set_error(std::string(status.status().message()));
    all_serving = all_serving && health->status() == "SERVING";
  }
  if (format == "json") {
    out << ToJson(report) << "\n";
  } else if (format == "csv") {
    out << "service,target,status,error\n";
    for (const v1::ServiceHealth& h : report.services()) {
      out << absl::StrJoin({h.name(), CsvField(h.target()), h.status(), CsvField(h.error())}, ",") << "\n";
    }
  } else {
    for (const v1::ServiceHealth& h : report.services()) {
      out << absl::StreamFormat("%-14s %-22s %s\n", h.name(), h.target(),
                                h.error().empty() ? h.status() : absl::StrCat("unreachable: ", h.error()));
    }
  }
  if (!all_serving) return absl::UnavailableError("not every service is SERVING");
  return absl::OkStatus();
}

absl::Status RunRemoteTrain(const client::ConnectOptions& trainer_options, const std::vector<std::string>& operands,
                            const RemoteTrainOptions& options, std::ostream& out) {
  const std::string& sub = operands[0];
  RETURN_IF_ERROR(CheckFormat(options.format, /*csv=*/sub == "list", absl::StrCat("train ", sub)));
  const bool json = options.format == "json";
  ASSIGN_OR_RETURN(client::TrainerClient trainer, client::TrainerClient::Create(trainer_options));
  if (sub == "submit") {
    if (options.spec.dataset().empty()) {
      return UsageError("train submit needs --data NAME (a dataset folder under the trainer's --data_root)");
    }
    if (options.spec.model_name().empty()) return UsageError("train submit needs --model NAME to publish as");
    absl::StatusOr<v1::Job> submitted = trainer.Submit(options.spec);
    // The spec is the flags: a spec the trainer refuses is a command line to fix.
    if (absl::IsInvalidArgument(submitted.status())) return UsageError(submitted.status().message());
    ASSIGN_OR_RETURN(v1::Job job, std::move(submitted));
    out << (json ? ToJson(job) : job.id()) << "\n";
    out.flush();
    return options.watch ? Watch(trainer, job.id(), json, out) : absl::OkStatus();
  }
  if (sub == "watch" || sub == "cancel") {
    if (operands.size() != 2) return UsageError(absl::StrCat("usage: dtfcn train ", sub, " JOB_ID"));
    if (sub == "watch") return Watch(trainer, operands[1], json, out);
    ASSIGN_OR_RETURN(v1::Job job, trainer.Cancel(operands[1]));
    if (json) {
      out << ToJson(job) << "\n";
      return absl::OkStatus();
    }
    out << job.id() << " " << v1::Job::State_Name(job.state())
        << (job.state() == v1::Job::RUNNING ? " (stops at the end of its current epoch)" : "") << "\n";
    return absl::OkStatus();
  }
  v1::Job::State state = v1::Job::STATE_UNSPECIFIED;
  if (!options.state.empty() && !v1::Job::State_Parse(absl::AsciiStrToUpper(options.state), &state)) {
    return UsageError("--state must be queued, running, succeeded, failed or cancelled");
  }
  ASSIGN_OR_RETURN(std::vector<v1::Job> jobs, trainer.List(state));
  if (json) {
    v1::ListJobsResponse list;
    list.mutable_jobs()->Assign(jobs.begin(), jobs.end());
    out << ToJson(list) << "\n";
  } else if (options.format == "csv") {
    PrintJobsCsv(jobs, out);
  } else {
    PrintJobsTable(jobs, out);
  }
  return absl::OkStatus();
}

}  // namespace dtfcn::cli
