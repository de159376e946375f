// gtgen-worker: thin; the logic is in gtgen::worker (worker.h).
#include "worker/worker.h"

int main(int argc, char** argv) { return gtgen::worker::WorkerMain(argc, argv); }
