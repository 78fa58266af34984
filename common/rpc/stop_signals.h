// SIGTERM and SIGINT for a program's stop sequence (drain, then exit), taken by one waiting
// thread whichever thread the kernel hands them to. Blocking them in main() before starting
// threads is not enough: libraries start threads while they load, before main() runs or when
// they are opened later (OpenImageIO's plug-ins pull in OpenBLAS and log4cplus, which do), and
// such a thread does not block them, so the signal's default action would kill the process
// there. A handler is installed that, on such a thread, forwards the signal to the waiting
// thread, which takes it with sigwait (as ThreadSanitizer needs: a handler that only wakes a
// reader of a pipe would be deferred by it until that read returned).
#pragma once

namespace tilecast::rpc {

// Installs the forwarding handler for SIGTERM and SIGINT and blocks both in the calling thread,
// which threads started afterwards inherit (so gRPC's threads never see them). Call once, from
// main(), before starting threads.
void InstallStopSignals();

// Blocks until the next SIGTERM or SIGINT and returns its number; one thread only.
int WaitForStopSignal();

}  // namespace tilecast::rpc
