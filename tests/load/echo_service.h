// A Segmenter service that computes nothing: Segment answers with one label
// per frame of the request, StreamSegment answers each chunk at once with a
// final label per frame (on gRPC's own threads). The benchmarks serve it from
// a child process to measure what gRPC and the kernel alone cost for the
// server's messages: the ceiling of any server built on them.
#ifndef DTFCN_TESTS_LOAD_ECHO_SERVICE_H_
#define DTFCN_TESTS_LOAD_ECHO_SERVICE_H_

#include <string>
#include <vector>

namespace dtfcn::load {

// Serves the echo service on 127.0.0.1 (a port of its own) until killed;
// prints "... listening on 127.0.0.1:PORT, metrics on 127.0.0.1:0" for
// testing::ServerProcess. Returns 1 if it cannot listen.
int ServeEcho();

// The argv that runs this program again as the echo service (`flag` is the
// program's own flag that calls ServeEcho), under taskset on `cpu` if >= 0.
std::vector<std::string> EchoServiceArgv(const std::string& flag, int cpu = -1);

}  // namespace dtfcn::load

#endif  // DTFCN_TESTS_LOAD_ECHO_SERVICE_H_
