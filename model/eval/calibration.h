// Temperature scaling (Guo et al., "On Calibration of Modern Neural
// Networks", 2017): the held-out statistics it needs, summed over folds, the
// fit, and the expected calibration error. No LibTorch: model/train fills the
// statistics from logits (AddCalibrationFrame here is the reference for one frame).
#ifndef DTFCN_MODEL_EVAL_CALIBRATION_H_
#define DTFCN_MODEL_EVAL_CALIBRATION_H_

#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "dtfcn/v1/model.pb.h"

namespace dtfcn {

inline constexpr int kCalibrationBins = 15;

// The temperatures tried: 2^(k/8) for k = -16..24, 0.25 to 8 in steps of
// 9 %; 1 is on the grid, so the fit never does worse than no scaling.
const std::vector<double>& CalibrationTemperatures();

// Empty statistics on the grid, ready to add frames to.
v1::CalibrationStats NewCalibrationStats();

// Adds one frame: its logits and its true label.
void AddCalibrationFrame(std::span<const float> logits, int label, v1::CalibrationStats* stats);

// Sums statistics of the same grid (folds of one job); INVALID_ARGUMENT if the grids differ.
absl::Status AddCalibrationStats(const v1::CalibrationStats& from, v1::CalibrationStats* into);

// Expected calibration error in percent at grid index `t`: the frame-weighted
// mean over bins of |accuracy - mean top probability|.
double ExpectedCalibrationError(const v1::CalibrationStats& stats, int t);

// The temperature of least summed NLL, with ECE and NLL before and after; a
// Calibration with temperature 0 when there are no frames.
v1::Calibration FitTemperature(const v1::CalibrationStats& stats);

// Drops every fold's held-out statistics (calibration_stats, novelty_stats:
// some 20 KB a fold), keeping the fits: they are needed only until the last
// fold is aggregated, not in a card or by clients.
void ClearFoldStatistics(v1::CrossValidation* cv);

// What the server divides logits by: the card's fitted temperature, or 1.
double SoftmaxTemperature(const v1::ModelCard& card);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_EVAL_CALIBRATION_H_
