// EVENTS.csv of tests/data/mocap/gait: every foot event of the gait trials
// as an independent reader (not this project's code) found it, so that tests
// compare our C3D reader with it.
#ifndef DTFCN_TESTS_UNIT_EVENTS_CSV_H_
#define DTFCN_TESTS_UNIT_EVENTS_CSV_H_

#include <cstdint>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"

namespace dtfcn::testing {

struct CsvEvent {
  std::string context, label;  // e.g. Left, Foot Strike
  double time_s = 0, rate = 0;
  int64_t first_frame = 0, last_frame = 0;  // 1-based capture frames of the stored data
  int64_t index = 0;                        // frame index in the stored data, 0-based
  bool in_range = false;                    // index lies in the stored frames
};

// By file (relative to the gait folder), in the order of the file's events;
// an empty map if the CSV cannot be read or a row is malformed.
inline std::map<std::string, std::vector<CsvEvent>> ReadEventsCsv(const std::string& path) {
  std::map<std::string, std::vector<CsvEvent>> out;
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) return {};  // header
  while (std::getline(in, line)) {
    const std::vector<std::string> f = absl::StrSplit(line, ',');
    CsvEvent e;
    if (f.size() != 10 || !absl::SimpleAtod(f[1], &e.rate) || !absl::SimpleAtoi(f[2], &e.first_frame) ||
        !absl::SimpleAtoi(f[3], &e.last_frame) || !absl::SimpleAtod(f[6], &e.time_s) ||
        !absl::SimpleAtoi(f[8], &e.index)) {
      return {};
    }
    e.context = f[4];
    e.label = f[5];
    e.in_range = f[9] == "1";
    out[f[0]].push_back(e);
  }
  return out;
}

}  // namespace dtfcn::testing

#endif  // DTFCN_TESTS_UNIT_EVENTS_CSV_H_
