// Foot strikes of a model with the Zeni rule's at the take's two ends.
//
// A network of dilated convolutions sees a frame near a take's first or last
// frame with one side of its context missing (zero padding), and on real lab
// trials, which labs often cut a few frames from a strike, it places those
// strikes 50-90 ms inward. The kinematic rule needs only the ±0.3 s around
// the heel's extreme, so it still finds them, but with its own timing (about
// 30 ms early against these labs). Here the rule's strikes near the ends are
// shifted to the model's timing, measured on the same take: the median of
// model minus rule over the strikes both give away from the ends. No truth is
// used; a take without such pairs keeps the rule's own timing.
#ifndef DTFCN_MODEL_EVAL_HYBRID_STRIKES_H_
#define DTFCN_MODEL_EVAL_HYBRID_STRIKES_H_

#include "model/io/gait.h"

namespace dtfcn {

// A strike within this many seconds of the first or last frame is the rule's.
inline constexpr double kRuleEndSeconds = 0.15;
// A model strike and a rule strike of the same foot this close are of one step
// (the rule takes the extreme of ±0.3 s, zeni.h): the rule's replaces it.
inline constexpr double kSameStepSeconds = 0.3;
// Model and rule strikes this close form a pair for the timing offset.
inline constexpr double kAlignSeconds = 0.15;

// `model` and `rule` strikes of a take spanning [first_s, last_s] (capture
// times of its first and last frame). Foot-offs are not touched (the model
// gives none): the result's are the model's.
FootEvents HybridStrikes(const FootEvents& model, const FootEvents& rule, double first_s, double last_s);

// The offset added to the rule's strikes: the median of model - rule over the
// model's strikes at least kRuleEndSeconds from either end that have a rule
// strike of the same foot within kAlignSeconds; 0 without any.
double RuleToModelOffset(const FootEvents& model, const FootEvents& rule, double first_s, double last_s);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_EVAL_HYBRID_STRIKES_H_
