// tilecast's locks (coordinator and worker): absl::Mutex and absl::CondVar, annotated for clang's
// -Wthread-safety (ABSL_GUARDED_BY and friends work on these types) and made visible to
// ThreadSanitizer.
//
// Why a wrapper: Debian's libabsl is built without -fsanitize=thread, so absl::Mutex::Lock is
// uninstrumented code that synchronises through raw futexes. A TSAN build of tilecast would see
// no happens-before edge through such a lock and report every guarded access as a race. Under
// TSAN these wrappers tell the runtime about each lock and unlock (the same annotations absl
// itself emits when it is built with TSAN); in every other build they are plain forwarding
// calls that inline away.
#pragma once

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"

#if defined(__SANITIZE_THREAD__)
#define TILECAST_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define TILECAST_TSAN 1
#endif
#endif

#ifdef TILECAST_TSAN
#include <sanitizer/tsan_interface.h>
#endif

namespace tilecast {

class CondVar;

class ABSL_LOCKABLE Mutex {
 public:
  Mutex() {
#ifdef TILECAST_TSAN
    __tsan_mutex_create(this, 0);
#endif
  }
  ~Mutex() {
#ifdef TILECAST_TSAN
    __tsan_mutex_destroy(this, 0);
#endif
  }
  Mutex(const Mutex&) = delete;
  Mutex& operator=(const Mutex&) = delete;

  void Lock() ABSL_EXCLUSIVE_LOCK_FUNCTION() {
    BeforeLock();
    mu_.Lock();
    AfterLock();
  }
  void Unlock() ABSL_UNLOCK_FUNCTION() {
    BeforeUnlock();
    mu_.Unlock();
    AfterUnlock();
  }

  // absl::Mutex::Await and friends: block until `condition` holds, with the lock held on
  // return. absl evaluates the condition with the lock held, on this thread or on the thread
  // that is unlocking; under TSAN each evaluation acquires and releases this lock's clock, so its
  // reads are ordered with the writers like any other access under the lock.
  void Await(const absl::Condition& condition) ABSL_EXCLUSIVE_LOCKS_REQUIRED(this) {
    const Visible visible{this, &condition};
    BeforeUnlock();
    AfterUnlock();
    mu_.Await(visible.condition());
    BeforeLock();
    AfterLock();
  }
  // True if the condition holds (it may have become true as the time ran out).
  bool AwaitWithTimeout(const absl::Condition& condition, absl::Duration timeout)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(this) {
    const Visible visible{this, &condition};
    BeforeUnlock();
    AfterUnlock();
    const bool holds = mu_.AwaitWithTimeout(visible.condition(), timeout);
    BeforeLock();
    AfterLock();
    return holds;
  }
  bool AwaitWithDeadline(const absl::Condition& condition, absl::Time deadline)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(this) {
    const Visible visible{this, &condition};
    BeforeUnlock();
    AfterUnlock();
    const bool holds = mu_.AwaitWithDeadline(visible.condition(), deadline);
    BeforeLock();
    AfterLock();
    return holds;
  }

 private:
  friend class CondVar;
  // absl::CondVar::Wait releases and re-acquires the absl::Mutex inside the library; these
  // bracket it so TSAN sees the same release and acquire.
  void BeforeLock() {
#ifdef TILECAST_TSAN
    __tsan_mutex_pre_lock(this, 0);
#endif
  }
  void AfterLock() {
#ifdef TILECAST_TSAN
    __tsan_mutex_post_lock(this, 0, 0);
#endif
  }
  void BeforeUnlock() {
#ifdef TILECAST_TSAN
    __tsan_mutex_pre_unlock(this, 0);
#endif
  }
  void AfterUnlock() {
#ifdef TILECAST_TSAN
    __tsan_mutex_post_unlock(this, 0);
#endif
  }

  // A condition whose evaluations TSAN sees as made under this lock.
  struct Visible {
    Mutex* mutex;
    const absl::Condition* inner;
    bool Eval() const {
#ifdef TILECAST_TSAN
      __tsan_acquire(mutex);
      const bool holds = inner->Eval();
      __tsan_release(mutex);
      return holds;
#else
      return inner->Eval();
#endif
    }
    absl::Condition condition() const { return absl::Condition(this, &Visible::Eval); }
  };

  absl::Mutex mu_;
};

// Holds a Mutex for its scope.
class ABSL_SCOPED_LOCKABLE MutexLock {
 public:
  explicit MutexLock(Mutex* mu) ABSL_EXCLUSIVE_LOCK_FUNCTION(mu) : mu_(mu) { mu_->Lock(); }
  ~MutexLock() ABSL_UNLOCK_FUNCTION() { mu_->Unlock(); }
  MutexLock(const MutexLock&) = delete;
  MutexLock& operator=(const MutexLock&) = delete;

 private:
  Mutex* const mu_;
};

class CondVar {
 public:
  // Waits for a signal (or a spurious wakeup: callers loop on their condition).
  void Wait(Mutex* mu) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    mu->BeforeUnlock();
    mu->AfterUnlock();
    cv_.Wait(&mu->mu_);
    mu->BeforeLock();
    mu->AfterLock();
  }
  // Same, at most `timeout`; true if it timed out.
  bool WaitWithTimeout(Mutex* mu, absl::Duration timeout) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    mu->BeforeUnlock();
    mu->AfterUnlock();
    const bool timed_out = cv_.WaitWithTimeout(&mu->mu_, timeout);
    mu->BeforeLock();
    mu->AfterLock();
    return timed_out;
  }
  void SignalAll() { cv_.SignalAll(); }

 private:
  absl::CondVar cv_;
};

// absl::Notification on the visible Mutex: what happened before Notify() is ordered before what
// follows a successful wait, for ThreadSanitizer too.
class Notification {
 public:
  void Notify() ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    notified_ = true;
  }
  // True if notified within `timeout`.
  bool WaitForNotificationWithTimeout(absl::Duration timeout) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return mu_.AwaitWithTimeout(absl::Condition(&notified_), timeout);
  }

 private:
  Mutex mu_;
  bool notified_ ABSL_GUARDED_BY(mu_) = false;
};

}  // namespace tilecast
