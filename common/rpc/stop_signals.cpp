#include "common/rpc/stop_signals.h"

#include <fcntl.h>
#include <pthread.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>

namespace tilecast::rpc {
namespace {

int g_pipe[2] = {-1, -1};  // Written by the handler, read by WaitForStopSignal.

void OnStopSignal(int signal) {
  const int saved_errno = errno;
  const unsigned char number = static_cast<unsigned char>(signal);
  // A full pipe (hundreds of unread signals) drops this one: the program is stopping anyway.
  [[maybe_unused]] const ssize_t ignored = write(g_pipe[1], &number, 1);
  errno = saved_errno;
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
  if (g_pipe[0] < 0 && pipe2(g_pipe, O_CLOEXEC) != 0) return;  // WaitForStopSignal sigwaits.
  struct sigaction action = {};
  action.sa_handler = OnStopSignal;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART;
  sigaction(SIGTERM, &action, nullptr);
  sigaction(SIGINT, &action, nullptr);
}

int WaitForStopSignal() {
  const sigset_t set = StopSet();
  if (g_pipe[0] < 0) {  // No pipe (InstallStopSignals could not make one): the plain way.
    int signal = SIGTERM;
    sigwait(&set, &signal);
    return signal;
  }
  pthread_sigmask(SIG_UNBLOCK, &set, nullptr);
  unsigned char number = 0;
  while (true) {
    const ssize_t n = read(g_pipe[0], &number, 1);
    if (n == 1) return number;
    if (n < 0 && errno == EINTR) continue;
    return SIGTERM;  // Unreachable: the write end stays open for the process's life.
  }
}

}  // namespace tilecast::rpc
