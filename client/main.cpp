// tilecast: the command line client (see `tilecast --help` and client/cli.cpp).
#include "client/client.h"

int main(int argc, char** argv) { return tilecast::client::RunCli(argc, argv); }
