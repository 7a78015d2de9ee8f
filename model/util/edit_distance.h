// The Levenshtein distance, for "closest name" hints in error messages.
#ifndef DTFCN_MODEL_UTIL_EDIT_DISTANCE_H_
#define DTFCN_MODEL_UTIL_EDIT_DISTANCE_H_

#include "absl/strings/string_view.h"

namespace dtfcn {

// Insertions, deletions and substitutions that turn `a` into `b`.
int EditDistance(absl::string_view a, absl::string_view b);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_UTIL_EDIT_DISTANCE_H_
