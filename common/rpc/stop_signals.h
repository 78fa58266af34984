// SIGTERM and SIGINT for a program's stop sequence (drain, then exit), caught whichever thread
// the kernel hands them to. Blocking them in main() before starting threads is not enough:
// libraries start threads while they load, before main() runs (OpenImageIO's plug-ins pull in
// OpenBLAS and log4cplus, which do), and such a thread does not block them, so the signal's
// default action would kill the process there. Instead a handler is installed that only writes
// the signal's number to a pipe (async-signal-safe), and WaitForStopSignal reads it.
#pragma once

namespace tilecast::rpc {

// Installs the handler for SIGTERM and SIGINT and blocks both in the calling thread, which
// threads started afterwards inherit (so gRPC's threads never see EINTR from them). Call once,
// from main(), before starting threads.
void InstallStopSignals();

// Blocks until the next SIGTERM or SIGINT and returns its number. Unblocks both in the calling
// thread first, so that a signal always has a thread to land on.
int WaitForStopSignal();

}  // namespace tilecast::rpc
