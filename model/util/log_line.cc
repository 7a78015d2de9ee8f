#include "model/util/log_line.h"

#include <string>

namespace dtfcn {

void LogLine(std::ostream& out, std::string_view line) {
  std::string whole;
  whole.reserve(line.size() + 1);
  whole.append(line).push_back('\n');
  out.write(whole.data(), static_cast<std::streamsize>(whole.size()));  // one fwrite under stdio's lock
  out.flush();
}

}  // namespace dtfcn
