// A real Prometheus (Debian's package) scrapes a real dtfcn-server on
// loopback, with the alert rules of deploy/prometheus loaded; the test asks
// Prometheus's HTTP API whether the service's series arrived.
#include <signal.h>

#include <filesystem>
#include <thread>

#include "gtest/gtest.h"
#include "model/package/package.h"
#include "model/util/file_util.h"
#include "tests/integration/server_process.h"
#include "tests/unit/status_testing.h"
#include "tests/unit/test_models.h"

namespace dtfcn {
namespace {

namespace fs = std::filesystem;

TEST(PrometheusScrapeTest, ServiceSeriesArriveInPrometheus) {
  const fs::path dir = fs::path(::testing::TempDir()) / "prometheus_scrape_test";
  fs::remove_all(dir);
  ModelBundle bundle = testing::TinyCmuModel();
  ASSERT_OK(PublishPackage((dir / "repo" / "walker").string(), bundle).status());
  testing::ServerProcess server({DTFCN_SERVER_BINARY, "--model_repository", (dir / "repo").string(), "--port", "0",
                                 "--metrics_port", "0"});
  ASSERT_TRUE(server.started()) << server.output();

  // The shipped rules, and a scrape config pointing at this server.
  fs::create_directories(dir / "prometheus");
  fs::copy_file(fs::path(DTFCN_SOURCE_DIR) / "deploy/prometheus/alerts.yml", dir / "prometheus" / "alerts.yml");
  const std::string config = "global:\n  scrape_interval: 1s\n  evaluation_interval: 1s\nrule_files:\n  - alerts.yml\n"
                             "scrape_configs:\n  - job_name: dtfcn-server\n    static_configs:\n      - targets: ['127.0.0.1:" +
                             std::to_string(server.metrics_port()) + "']\n";
  ASSERT_OK(WriteFileAtomically((dir / "prometheus" / "prometheus.yml").string(), config));
  const int port = testing::FreePort();
  const pid_t prometheus = testing::SpawnProcess(
      {PROMETHEUS_BINARY, "--config.file=" + (dir / "prometheus" / "prometheus.yml").string(),
       "--storage.tsdb.path=" + (dir / "tsdb").string(), "--web.listen-address=127.0.0.1:" + std::to_string(port)},
      (dir / "prometheus.log").string());
  ASSERT_GT(prometheus, 0) << "cannot start " << PROMETHEUS_BINARY;

  auto query = [&](const std::string& promql) { return testing::HttpGet(port, "/api/v1/query?query=" + promql); };
  std::string build_info, loaded, rules;
  for (int i = 0; i < 300; ++i) {
    build_info = query("dtfcn_build_info");
    loaded = query("dtfcn_loaded_versions");
    if (build_info.find("dtfcn-server") != std::string::npos && loaded.find("walker") != std::string::npos) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  rules = testing::HttpGet(port, "/api/v1/rules");
  const std::string up = query("up");
  ::kill(prometheus, SIGTERM);
  testing::WaitProcess(prometheus);
  const std::string log = ReadFile((dir / "prometheus.log").string()).value_or("");
  EXPECT_NE(build_info.find("\"service\":\"dtfcn-server\""), std::string::npos) << build_info << "\n" << log;
  EXPECT_NE(loaded.find("\"model\":\"walker\""), std::string::npos) << loaded;
  EXPECT_NE(loaded.find("\"1\"]"), std::string::npos) << "one version ready: " << loaded;
  EXPECT_NE(up.find("\"job\":\"dtfcn-server\""), std::string::npos) << up;
  EXPECT_NE(rules.find("DtfcnNoModelReady"), std::string::npos) << "the shipped rules load: " << rules;
  EXPECT_EQ(server.Stop(SIGTERM), 0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace dtfcn
