// Gait events scored against a lab's: foot strikes (and foot-offs) matched
// one-to-one to the predicted ones of the same foot, at ±16 and ±50 ms.
//
// Labs mark the strides they analyse, not every stride, so a predicted event
// counts for precision only inside the labelled span (the first to the last
// true event of the trial, widened by the larger tolerance). Timing errors
// are those of the pairs matched at ±50 ms, predicted minus true.
#ifndef DTFCN_MODEL_EVAL_GAIT_SCORE_H_
#define DTFCN_MODEL_EVAL_GAIT_SCORE_H_

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "model/io/gait.h"

namespace dtfcn {

inline constexpr std::array<double, 2> kGaitTolerances = {0.016, 0.050};  // seconds

// One kind of event (strikes or foot-offs) of both feet; sums over trials.
struct EventScore {
  int64_t truth = 0;      // true events
  int64_t predicted = 0;  // predicted events inside the labelled span
  std::array<int64_t, 2> matched{};  // one-to-one pairs within kGaitTolerances[i]
  std::vector<double> errors_s;      // predicted - true, of the pairs matched at the larger tolerance

  void Add(const EventScore& other);
  double Recall(int tolerance) const;     // matched / truth; NaN without true events
  double Precision(int tolerance) const;  // matched / predicted; NaN without predictions
  double MedianAbsError() const;          // seconds; NaN without pairs
  double MeanAbsError() const;
  double Bias() const;  // mean signed error: < 0 predicts early
};

// The median of `values` (the mean of the middle two for an even count); NaN
// when empty.
double Median(std::vector<double> values);

struct GaitScore {
  EventScore strikes, offs;
  void Add(const GaitScore& other);
};

// `predicted` against `truth` (both per foot), as described above.
GaitScore ScoreGait(const FootEvents& truth, const FootEvents& predicted);

// The strikes a model implies, read off its own frames, finer than a
// frame. A step of a foot (a label naming `left_step` or `right_step`: the
// step, its begin or end) ends when that foot lands. `probabilities` [T, K]
// are at the model's `rate` (row t at time_of_first_frame + t / rate),
// `no_data` per frame (or empty).
//  - Where the most likely label leaves a step of a foot for anything but
//    another step of that foot (left_step to end_left_step is no strike),
//    the strike is where that foot's step probability (its step labels
//    summed) falls below the next label's, interpolated linearly between
//    the two frames; not at the take's end, nor into frames without data.
//  - The truth the models learn from puts a strike on the nearest frame of
//    the recording (`source_rate`), so the boundary they learn lies half a
//    source frame before it; that half frame is added back.
// No foot-offs: the step labels do not mark them.
FootEvents StrikesFromProbabilities(const std::vector<float>& probabilities, const std::vector<char>& no_data,
                                    const std::vector<std::string>& label_names, double time_of_first_frame,
                                    double rate, double source_rate);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_EVAL_GAIT_SCORE_H_
