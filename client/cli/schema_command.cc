#include "client/cli/schema_command.h"

#include "client/cli/proto_json.h"
#include "dtfcn/v1/model.pb.h"
#include "dtfcn/v1/records.pb.h"
#include "dtfcn/v1/segmenter.pb.h"
#include "dtfcn/v1/trainer.pb.h"

namespace dtfcn::cli {

absl::Status RunSchema(std::ostream& out) {
  const std::vector<JsonRecord> records = {
      {"take", v1::TakeRecord::descriptor(),
       "One motion file segmented: a line of `dtfcn segment --format json` and of `dtfcn ingest`'s output."},
      {"models", v1::ListModelsResponse::descriptor(), "`dtfcn models --format json`: every model and its versions."},
      {"model_card", v1::ModelCard::descriptor(), "`dtfcn models NAME --format json`: the card of a model's version."},
      {"jobs", v1::ListJobsResponse::descriptor(), "`dtfcn train list --format json`."},
      {"job", v1::Job::descriptor(),
       "`dtfcn train submit|cancel --format json`: the job (submit --watch: its first line)."},
      {"job_event", v1::JobEvent::descriptor(),
       "`dtfcn train watch --format json` (and submit --watch after the job): one line per event, flushed as it "
       "comes; the last holds the job's final state."},
      {"health", v1::HealthReport::descriptor(), "`dtfcn health --format json`."},
  };
  out << JsonSchemaOf(
      "dtfcn output",
      "Every JSON record the dtfcn tool prints, one per line. Every field is always present (zeros, empty strings "
      "and lists included); integers are JSON numbers (frame counts, versions and sizes stay below 2^53); floats are "
      "numbers, null only if not finite; enums are names; an absent message and an unset optional field are null. "
      "Field meanings: the proto messages of the same names in proto/dtfcn/v1/.",
      records);
  return absl::OkStatus();
}

}  // namespace dtfcn::cli
