// write_report: the files it promises, one <svg> per plot, the definitions, no external resources.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "pvm/scoring.h"
#include "test_support.h"

namespace pvm {
namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

std::string escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else
      o += c;
  }
  return o;
}

SequenceRun run(const std::string& tracker, const std::string& seq, double shift) {
  SequenceRun r;
  r.tracker = tracker;
  r.sequence = seq;
  r.width = r.height = 96;
  r.frames = {{std::nullopt, std::nullopt, 0.0},
              {Box{10, 10, 20, 20}, Box{10 + static_cast<int>(shift), 10, 20, 20}, 0.001},
              {Box{10, 10, 20, 20}, std::nullopt, 0.002},
              {std::nullopt, Box{1, 1, 5, 5}, 0.003}};
  return r;
}

TrackerReport report(const std::string& name, long steps, double shift) {
  TrackerReport t;
  t.tracker = name;
  t.training_steps = steps;
  t.runs = {run(name, "seq_a", shift), run(name, "seq,b", shift + 2)};
  t.total = score_runs(t.runs, Protocol::kPvm);
  for (const SequenceRun& r : t.runs) t.per_sequence.push_back(score_runs({r}, Protocol::kPvm));
  return t;
}

TEST(WriteReport, FilesPlotsAndDefinitions) {
  const std::string dir = test::temp_dir("report") + "/out";  // created by write_report
  const std::vector<TrackerReport> reports = {report("pvm:snap/1M", 1000000, 0), report("pvm:snap/2M", 2000000, 1),
                                              report("center", -1, 6)};
  write_report(dir, reports, Protocol::kPvm);

  for (const char* f : {"summary.csv", "per_sequence.csv", "summary.json", "report.html"}) {
    EXPECT_TRUE(fs::is_regular_file(fs::path(dir) / f)) << f;
  }
  for (const char* f : {"success.png", "precision.png", "accuracy.png", "training.png", "presence_pvm_snap_1M.png",
                        "presence_pvm_snap_2M.png", "presence_center.png"}) {
    const cv::Mat img = cv::imread((fs::path(dir) / f).string());
    EXPECT_FALSE(img.empty()) << f;
  }

  const std::string csv = slurp(fs::path(dir) / "summary.csv");
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "tracker,frames,present,auc,precision_at_20,accuracy_at_1,tp,tn,fp,fn,presence_score,mean_ms_per_frame,"
            "training_steps");
  EXPECT_EQ(count(csv, "\n"), 4u);
  EXPECT_NE(csv.find("\ncenter,8,4,"), std::string::npos);
  const std::string per = slurp(fs::path(dir) / "per_sequence.csv");
  EXPECT_EQ(count(per, "\n"), 7u);
  EXPECT_NE(per.find("center,\"seq,b\",4,2,"), std::string::npos);  // a comma in a name is quoted

  const auto j = nlohmann::json::parse(slurp(fs::path(dir) / "summary.json"));
  EXPECT_EQ(j["protocol"], "pvm");
  ASSERT_EQ(j["trackers"].size(), 3u);
  EXPECT_EQ(j["trackers"][2]["tracker"], "center");
  EXPECT_EQ(j["trackers"][0]["training_steps"], 1000000);
  EXPECT_EQ(j["trackers"][0]["total"]["success"]["values"].size(), 100u);
  EXPECT_EQ(j["trackers"][0]["total"]["tp"], 2);
  EXPECT_EQ(j["trackers"][0]["per_sequence"].size(), 2u);
  EXPECT_EQ(j["trackers"][0]["per_sequence"][1]["sequence"], "seq,b");

  const std::string html = slurp(fs::path(dir) / "report.html");
  // success, precision, accuracy, training, three pies
  EXPECT_EQ(count(html, "<svg"), 7u);
  EXPECT_EQ(count(html, "<svg class=\"pie\""), 3u);
  EXPECT_NE(html.find("Performance vs training"), std::string::npos);
  EXPECT_NE(html.find("AUC"), std::string::npos);
  EXPECT_NE(html.find("P@20"), std::string::npos);
  EXPECT_NE(html.find("A@1"), std::string::npos);
  EXPECT_EQ(html.find("http"), std::string::npos);  // self-contained: no network
  EXPECT_EQ(html.find("<script"), std::string::npos);
  const std::string defs = metric_definitions(Protocol::kPvm);
  for (size_t p = 0; p < defs.size();) {
    size_t e = defs.find("\n\n", p);
    if (e == std::string::npos) e = defs.size();
    std::string para = defs.substr(p, e - p);
    while (!para.empty() && para.back() == '\n') para.pop_back();
    if (!para.empty()) {
      EXPECT_NE(html.find("<p>" + escape(para) + "</p>"), std::string::npos) << para;
    }
    p = e + 2;
  }
}

TEST(WriteReport, NoTrainingPlotWithoutTwoSnapshots) {
  const std::string dir = test::temp_dir("report_plain");
  // The same sanitized name twice still gives two pie files.
  write_report(dir, {report("a:b", 5, 0), report("a/b", -1, 3)}, Protocol::kOtb);
  EXPECT_FALSE(fs::exists(fs::path(dir) / "training.png"));
  EXPECT_TRUE(fs::exists(fs::path(dir) / "presence_a_b.png"));
  EXPECT_TRUE(fs::exists(fs::path(dir) / "presence_a_b_2.png"));
  const std::string html = slurp(fs::path(dir) / "report.html");
  EXPECT_EQ(count(html, "<svg"), 5u);
  EXPECT_EQ(html.find("Performance vs training"), std::string::npos);
  EXPECT_NE(html.find("a:b"), std::string::npos);
  EXPECT_EQ(nlohmann::json::parse(slurp(fs::path(dir) / "summary.json"))["protocol"], "otb");
}

// Labels are shortened on a character boundary (a cut inside "é" once made the page invalid UTF-8), and
// the page and definitions give the resolution the run used.
TEST(WriteReport, LongUtf8NamesAndTheResolutionUsed) {
  const std::string dir = test::temp_dir("report_utf8");
  std::string name = "pvm:";
  for (int i = 0; i < 30; ++i) name += "é";
  write_report(dir, {report(name, 5, 0)}, Protocol::kPvm, 8);
  const std::string html = slurp(fs::path(dir) / "report.html");
  EXPECT_NO_THROW((void)nlohmann::json(html).dump()) << "report.html is not valid UTF-8";
  EXPECT_NE(html.find("PVM_SPEC.md 6.1/6.2 at 8x8"), std::string::npos);
  EXPECT_NE(html.find("resized to 8x8"), std::string::npos);
  EXPECT_EQ(html.find("96x96"), std::string::npos);
  EXPECT_NE(metric_definitions(Protocol::kPvm, 8).find("50 pixels at 8x8"), std::string::npos);
  EXPECT_NE(metric_definitions(Protocol::kPvm).find("resized to 96x96"), std::string::npos);
}

TEST(WriteReport, EmptyReportStillWritesEveryFile) {
  const std::string dir = test::temp_dir("report_empty");
  write_report(dir, {}, Protocol::kPvm);
  for (const char* f : {"summary.csv", "per_sequence.csv", "summary.json", "report.html", "success.png"}) {
    EXPECT_TRUE(fs::exists(fs::path(dir) / f)) << f;
  }
}

}  // namespace
}  // namespace pvm
