#include "model/util/version.h"

namespace dtfcn {

const char* ProductVersion() { return DTFCN_VERSION; }

}  // namespace dtfcn
