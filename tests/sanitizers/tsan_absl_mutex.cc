// ThreadSanitizer build only (-DDTFCN_TSAN=ON).
//
// Debian's abseil is not compiled with TSan, so the ordering an absl::Mutex
// gives is invisible to it and every field a mutex guards would look racy.
// The TSan build links our objects with -Wl,--wrap=<symbol> for the
// absl::Mutex entry points they call (CMakeLists.txt lists them); the
// wrappers below call the real functions and report each lock and unlock to
// TSan through its mutex annotations, as abseil does when it is built with
// TSan itself. (Destruction is not reported: gRPC's header code destroys
// its mutexes after handoffs inside libgrpc that TSan cannot see either.)
//
// Await releases and retakes the lock inside abseil, where no annotation can
// reach, so here it becomes a loop of annotated unlock / short sleep / relock
// around Condition::Eval: the same contract (returns holding the lock once the
// condition holds), visible to TSan.
#include <sanitizer/tsan_interface.h>

#include <type_traits>

#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"

// The symbol names below carry Debian bookworm's inline namespace.
static_assert(std::is_same_v<absl::Mutex, absl::debian3::Mutex>, "update the wrapped symbol names");

extern "C" {
void __real__ZN4absl7debian35Mutex4LockEv(absl::Mutex* mu);
void __real__ZN4absl7debian35Mutex6UnlockEv(absl::Mutex* mu);
}

namespace {

void Lock(absl::Mutex* mu) {
  __tsan_mutex_pre_lock(mu, 0);
  __real__ZN4absl7debian35Mutex4LockEv(mu);
  __tsan_mutex_post_lock(mu, 0, 0);
}

void Unlock(absl::Mutex* mu) {
  __tsan_mutex_pre_unlock(mu, 0);
  __real__ZN4absl7debian35Mutex6UnlockEv(mu);
  __tsan_mutex_post_unlock(mu, 0);
}

// Waits, lock held on entry and on return, until `condition` holds or `deadline` passes.
bool AwaitUntil(absl::Mutex* mu, const absl::Condition& condition, absl::Time deadline) {
  while (!condition.Eval()) {
    if (absl::Now() >= deadline) return false;
    Unlock(mu);
    absl::SleepFor(absl::Microseconds(200));
    Lock(mu);
  }
  return true;
}

}  // namespace

extern "C" {

void __wrap__ZN4absl7debian35Mutex4LockEv(absl::Mutex* mu) { Lock(mu); }

void __wrap__ZN4absl7debian35Mutex6UnlockEv(absl::Mutex* mu) { Unlock(mu); }

void __wrap__ZN4absl7debian35Mutex5AwaitERKNS0_9ConditionE(absl::Mutex* mu, const absl::Condition& condition) {
  AwaitUntil(mu, condition, absl::InfiniteFuture());
}

bool __wrap__ZN4absl7debian35Mutex16AwaitWithTimeoutERKNS0_9ConditionENS0_8DurationE(
    absl::Mutex* mu, const absl::Condition& condition, absl::Duration timeout) {
  return AwaitUntil(mu, condition, absl::Now() + timeout);
}

bool __wrap__ZN4absl7debian35Mutex17AwaitWithDeadlineERKNS0_9ConditionENS0_4TimeE(
    absl::Mutex* mu, const absl::Condition& condition, absl::Time deadline) {
  return AwaitUntil(mu, condition, deadline);
}

}  // extern "C"
