#include "common/rpc/stop_signals.h"

#include <pthread.h>
#include <signal.h>

#include <atomic>

namespace tilecast::rpc {
namespace {

// The thread parked in WaitForStopSignal, once there is one.
std::atomic<bool> g_have_waiter{false};
pthread_t g_waiter;
// A stop signal that landed before any thread waited (on a thread of a library's), replayed
// to the first waiter.
std::atomic<int> g_early_signal{0};  // Lock-free: async-signal-safe.

// Runs only on threads that do not block the signals: threads libraries started before
// main() blocked them. It hands the signal to the waiting thread, which blocks it and takes it
// with sigwait (pthread_kill is async-signal-safe).
void ForwardStopSignal(int signal) {
  if (g_have_waiter.load(std::memory_order_acquire)) {
    pthread_kill(g_waiter, signal);
  } else {
    g_early_signal.store(signal, std::memory_order_relaxed);
  }
}

sigset_t StopSet() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  return set;
}

}  // namespace

void InstallStopSignals() {
  const sigset_t set = StopSet();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  struct sigaction action = {};
  action.sa_handler = ForwardStopSignal;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART;
  sigaction(SIGTERM, &action, nullptr);
  sigaction(SIGINT, &action, nullptr);
}

int WaitForStopSignal() {
  const sigset_t set = StopSet();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);  // sigwait takes them; the handler never runs here.
  if (!g_have_waiter.load(std::memory_order_relaxed)) {  // Set once: handlers read it after.
    g_waiter = pthread_self();
    g_have_waiter.store(true, std::memory_order_release);
  }
  if (const int early = g_early_signal.exchange(0, std::memory_order_relaxed); early != 0) {
    return early;
  }
  int signal = SIGTERM;
  sigwait(&set, &signal);
  return signal;
}

}  // namespace tilecast::rpc
