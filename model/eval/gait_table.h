// Gait scores as the results carry them (v1::GaitTrialMetrics) and as the
// trainer prints them: rows per trial, the model's strikes and the hybrid's
// beside the Zeni rule's strikes and foot-offs (gait_score.h has the scoring).
#ifndef DTFCN_MODEL_EVAL_GAIT_TABLE_H_
#define DTFCN_MODEL_EVAL_GAIT_TABLE_H_

#include <string>
#include <vector>

#include "dtfcn/v1/model.pb.h"
#include "model/eval/gait_score.h"

namespace dtfcn {

v1::GaitEventMetrics ToProto(const EventScore& score);
EventScore FromProto(const v1::GaitEventMetrics& metrics);

// A trial's events: the lab's, the model's strikes, the Zeni rule's, the
// hybrid's strikes (hybrid_strikes.h).
struct GaitTrialEvents {
  FootEvents lab, model, zeni, hybrid;
};

// A trial's scores, each by the same scoring.
struct GaitTrialScores {
  GaitScore model, zeni, hybrid;
};

// A trial's model, Zeni and hybrid scores, and its events.
v1::GaitTrialMetrics GaitTrialToProto(const std::string& trial, const GaitTrialScores& scores,
                                      const GaitTrialEvents& events);

// Every fold's gait trials, in fold order.
std::vector<const v1::GaitTrialMetrics*> GaitTrialsOf(const v1::CrossValidation& cv);

// Every trial of `trials` pooled, named "pooled (N trials)".
v1::GaitTrialMetrics PoolGaitTrials(const std::vector<const v1::GaitTrialMetrics*>& trials);

// The table: a header, three rows per trial (model, hybrid, Zeni), and the pool's rows
// when there is more than one trial.
std::string FormatGaitTable(const std::vector<const v1::GaitTrialMetrics*>& trials);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_EVAL_GAIT_TABLE_H_
