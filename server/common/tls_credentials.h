// Server credentials from PEM files, shared by dtfcn-server and
// dtfcn-trainer: plaintext, TLS, or mutual TLS.
#ifndef DTFCN_SERVER_COMMON_TLS_CREDENTIALS_H_
#define DTFCN_SERVER_COMMON_TLS_CREDENTIALS_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "grpcpp/security/server_credentials.h"

namespace dtfcn::server {

struct TlsFiles {
  std::string cert;       // PEM server certificate (chain)
  std::string key;        // PEM private key of `cert`
  std::string client_ca;  // PEM CA; set = clients must present a certificate it signed
};

// Plaintext when every file is empty; TLS with cert + key; mutual TLS when
// client_ca is set too. Errors name the flag and the unreadable file.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> ServerCredentialsFromFiles(const TlsFiles& files);

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_TLS_CREDENTIALS_H_
