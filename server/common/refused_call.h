// The reactor of a streaming call refused before it starts (draining,
// unauthorised): it finishes with the status and deletes itself.
#ifndef DTFCN_SERVER_COMMON_REFUSED_CALL_H_
#define DTFCN_SERVER_COMMON_REFUSED_CALL_H_

#include <utility>

#include <grpcpp/support/server_callback.h>
#include <grpcpp/support/status.h>

#include "server/common/tsan_handoff.h"

namespace dtfcn::server {

// Reactor is the call's grpc::ServerReadReactor<…>, ServerWriteReactor<…>
// or ServerBidiReactor<…>; return `new RefusedCall<Reactor>(status)` from
// the service method.
template <class Reactor>
class RefusedCall final : public Reactor {
 public:
  explicit RefusedCall(grpc::Status status) {
    BeforeGrpcOperation(this);
    this->Finish(std::move(status));
  }
  void OnDone() override {
    InGrpcCallback(this);
    delete this;
  }
};

}  // namespace dtfcn::server

#endif  // DTFCN_SERVER_COMMON_REFUSED_CALL_H_
