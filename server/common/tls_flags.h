// --tls_cert, --tls_key and --tls_client_ca: one definition for both
// services (their --help lists them through kTlsFlagsFile).
#ifndef DTFCN_SERVER_COMMON_TLS_FLAGS_H_
#define DTFCN_SERVER_COMMON_TLS_FLAGS_H_

#include "server/common/tls_credentials.h"

namespace dtfcn::server {

inline constexpr char kTlsFlagsFile[] = "server/common/tls_flags.cc";

TlsFiles TlsFilesFromFlags();

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_TLS_FLAGS_H_
