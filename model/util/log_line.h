// A service's log line, written whole.
#ifndef DTFCN_MODEL_UTIL_LOG_LINE_H_
#define DTFCN_MODEL_UTIL_LOG_LINE_H_

#include <ostream>
#include <string_view>

namespace dtfcn {

// Writes `line` and a newline to `out` in one call, then flushes. Each `<<`
// of `out << a << b << std::endl` is its own write, so lines printed by two
// threads at once can interleave mid-line (a job's log line splitting the
// "listening on HOST:PORT" line that scripts read the port from).
void LogLine(std::ostream& out, std::string_view line);

}  // namespace dtfcn

#endif  // DTFCN_MODEL_UTIL_LOG_LINE_H_
