// `dtfcn` commands that talk to the running services: models, health, and
// train submit|watch|list|cancel (the trainer service).
#ifndef DTFCN_CLIENT_CLI_SERVICE_COMMANDS_H_
#define DTFCN_CLIENT_CLI_SERVICE_COMMANDS_H_

#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "client/lib/client.h"
#include "dtfcn/v1/trainer.pb.h"

namespace dtfcn::cli {

// `format` is table, json (output_format.h) or, where a table fits, csv.

// `dtfcn models [NAME]`: every model and its versions (json: a
// ListModelsResponse), or one model's card (json: the ModelCard; no csv).
absl::Status RunModels(const client::ConnectOptions& server, const std::vector<std::string>& operands,
                       const std::string& format, std::ostream& out);

// `dtfcn health`: both services (json: a HealthReport); UNAVAILABLE unless both are SERVING.
absl::Status RunHealth(const client::ConnectOptions& server, const client::ConnectOptions& trainer,
                       const std::string& format, std::ostream& out);

struct RemoteTrainOptions {
  v1::JobSpec spec;  // dataset, architecture, training, model name, publish policy
  bool watch = false;  // submit: then watch the job to its end
  std::string state;   // list: only jobs in this state
  // json: submit and cancel print the Job, watch one JobEvent per line as
  // it comes, list a ListJobsResponse; csv: list only.
  std::string format = "table";
};

// `dtfcn train submit|watch ID|list|cancel ID`.
absl::Status RunRemoteTrain(const client::ConnectOptions& trainer, const std::vector<std::string>& operands,
                            const RemoteTrainOptions& options, std::ostream& out);

}  // namespace dtfcn::cli

#endif  // DTFCN_CLIENT_CLI_SERVICE_COMMANDS_H_
