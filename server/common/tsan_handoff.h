// gRPC runs a reactor's On*() callbacks after the operations that led to
// them (StartRead, StartWrite, Finish, StartCall), and OnDone() after every
// other callback has returned; it orders these through synchronisation
// inside libgrpc. Debian's libgrpc is not built with
// ThreadSanitizer, so in our TSan build (tests/sanitizers/tsan.sh) that
// order is invisible and every field a reactor hands to its callbacks would
// look racy. These two calls state it; outside TSan builds they are nothing.
#ifndef DTFCN_SERVER_COMMON_TSAN_HANDOFF_H_
#define DTFCN_SERVER_COMMON_TSAN_HANDOFF_H_

#if defined(__SANITIZE_THREAD__)
#include <sanitizer/tsan_interface.h>
#endif

namespace dtfcn {

// Call right before starting a gRPC operation on `reactor`.
inline void BeforeGrpcOperation(const void* reactor) {
#if defined(__SANITIZE_THREAD__)
  __tsan_release(const_cast<void*>(reactor));
#endif
}

// Call first thing in OnDone() of `reactor`.
inline void InGrpcCallback(const void* reactor) {
#if defined(__SANITIZE_THREAD__)
  __tsan_acquire(const_cast<void*>(reactor));
#endif
}

// Declare first thing in every other On*() callback of `reactor`: what it
// did is then ordered before OnDone() too.
class GrpcCallbackScope {
 public:
  explicit GrpcCallbackScope(const void* reactor) : reactor_(reactor) { InGrpcCallback(reactor_); }
  ~GrpcCallbackScope() { BeforeGrpcOperation(reactor_); }
  GrpcCallbackScope(const GrpcCallbackScope&) = delete;
  GrpcCallbackScope& operator=(const GrpcCallbackScope&) = delete;

 private:
  const void* reactor_;
};

}  // namespace dtfcn

#endif  // DTFCN_SERVER_COMMON_TSAN_HANDOFF_H_
