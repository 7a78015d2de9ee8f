// SIGTERM / SIGINT as a flag the main loop waits on. A handler (not a
// blocked mask with sigwait) because libraries start threads before main()
// that do not block signals: with a mask, a signal landing on one of them
// would kill the process instead of draining it.
#ifndef DTFCN_SERVER_COMMON_STOP_SIGNAL_H_
#define DTFCN_SERVER_COMMON_STOP_SIGNAL_H_

#include "absl/time/time.h"

namespace dtfcn::server {

// Installs the handlers; call once, early in main().
void InstallStopSignalHandlers();
// Waits up to `timeout` for SIGTERM or SIGINT; true once one has arrived
// (and on every later call). Signals after the first change nothing.
bool WaitForStopSignal(absl::Duration timeout);

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_STOP_SIGNAL_H_
