// A real Prometheus (Debian's package) scrapes a real dtfcn-server on
// loopback, with the alert rules of deploy/prometheus loaded; the test asks
// Prometheus's HTTP API whether the service's series arrived.
#include <signal.h>

#include <cstdlib>
#include <filesystem>
#include <sstream>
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

// The series of a /metrics page as promtool input: every dtfcn_ sample,
// with job and instance labels as Prometheus adds them, constant for 10 min.
std::string PageAsPromtoolSeries(const std::string& page) {
  std::string out;
  std::istringstream lines(page);
  for (std::string line; std::getline(lines, line);) {
    if (!line.starts_with("dtfcn_")) continue;
    const size_t space = line.rfind(' ');
    std::string series = line.substr(0, space), value = line.substr(space + 1);
    const std::string target = "job=\"dtfcn-server\", instance=\"s1:9090\"";
    const size_t brace = series.find('{');
    series = brace == std::string::npos ? series + "{" + target + "}"
                                        : series.substr(0, brace + 1) + target + "," + series.substr(brace + 1);
    out += "      - series: '" + series + "'\n        values: '" + value + "x10'\n";
  }
  return out;
}

// promtool's verdict on the shipped rules fed the page a real server exports:
// DtfcnNoModelReady fires for it (`fires`) or stays quiet.
std::string PromtoolOnPage(const fs::path& dir, const std::string& page, bool fires) {
  fs::copy_file(fs::path(DTFCN_SOURCE_DIR) / "deploy/prometheus/alerts.yml", dir / "alerts.yml",
                fs::copy_options::overwrite_existing);
  std::string test = "rule_files:\n  - alerts.yml\nevaluation_interval: 1m\ntests:\n  - interval: 1m\n"
                     "    input_series:\n" +
                     PageAsPromtoolSeries(page) +
                     "    alert_rule_test:\n      - eval_time: 6m\n        alertname: DtfcnNoModelReady\n";
  test += fires ? "        exp_alerts:\n          - exp_labels: {severity: page, job: dtfcn-server, instance: \"s1:9090\"}\n"
                  "            exp_annotations:\n              summary: \"dtfcn-server s1:9090 has no model version ready "
                  "(health is NOT_SERVING)\"\n"
                : "        exp_alerts: []\n";
  EXPECT_OK(WriteFileAtomically((dir / "page_test.yml").string(), test));
  const std::string command = "cd '" + dir.string() + "' && promtool test rules page_test.yml > promtool.out 2>&1";
  const int status = std::system(command.c_str());
  return status == 0 ? "" : ReadFile((dir / "promtool.out").string()).value_or("?") + "\n" + test;
}

// The page an empty server exports must fire the "no model ready" alert, and
// the page of the same server once a version is ready must not: the rule is
// tested on exactly the series the server writes, not on made-up ones.
TEST(PrometheusScrapeTest, NoModelReadyFiresOnTheSeriesAnEmptyServerExports) {
  const fs::path dir = fs::path(::testing::TempDir()) / "prometheus_page_test";
  fs::remove_all(dir);
  fs::create_directories(dir / "repo");
  testing::ServerProcess server({DTFCN_SERVER_BINARY, "--model_repository", (dir / "repo").string(), "--port", "0",
                                 "--metrics_port", "0", "--repository_poll_seconds", "0.2"});
  ASSERT_TRUE(server.started()) << server.output();
  const std::string empty = testing::HttpGet(server.metrics_port(), "/metrics");
  EXPECT_NE(empty.find("\ndtfcn_ready 0"), std::string::npos) << empty;
  EXPECT_EQ(PromtoolOnPage(dir, empty, /*fires=*/true), "");

  ModelBundle bundle = testing::TinyCmuModel();
  ASSERT_OK(PublishPackage((dir / "repo" / "walker").string(), bundle).status());
  std::string ready;
  for (int i = 0; i < 300 && ready.find("\ndtfcn_ready 1") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    ready = testing::HttpGet(server.metrics_port(), "/metrics");
  }
  ASSERT_NE(ready.find("\ndtfcn_ready 1"), std::string::npos) << ready;
  EXPECT_EQ(PromtoolOnPage(dir, ready, /*fires=*/false), "");

  // The model's folder removed: its series drops to 0 (not its last value) and the server is not ready.
  fs::remove_all(dir / "repo" / "walker");
  std::string gone;
  const std::string walker_gone = "dtfcn_loaded_versions{model=\"walker\"} 0";
  for (int i = 0; i < 300 && gone.find(walker_gone) == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    gone = testing::HttpGet(server.metrics_port(), "/metrics");
  }
  EXPECT_NE(gone.find(walker_gone), std::string::npos) << gone;
  EXPECT_NE(gone.find("\ndtfcn_ready 0"), std::string::npos) << gone;
  EXPECT_EQ(PromtoolOnPage(dir, gone, /*fires=*/true), "");
  EXPECT_EQ(server.Stop(SIGTERM), 0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace dtfcn
