// The HTML report: the embedded data against the CSV/JSON the eval report writes (the oracle),
// failure words, bad input, and the page size at navtest's 12,000 scenes.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <set>

#include "prix/core/atomic_file.h"
#include "prix/eval/cases.h"
#include "prix/report/report.h"
#include "prix/scene/dataset_folder.h"
#include "prix/world/dataset.h"
#include "prix/world/world.h"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace prix;

namespace {

fs::path temp_dir(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("prix_report_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

// The JSON the page renders, read back out of report.html.
json page_data(const fs::path& html) {
  const std::string s = read_file(html.string());
  const std::string open = "<script id=\"prix-data\" type=\"application/json\">";
  auto a = s.find(open);
  EXPECT_NE(a, std::string::npos);
  a += open.size();
  auto b = s.find("</script>", a);
  return json::parse(s.substr(a, b - a));
}

std::vector<std::vector<std::string>> read_csv(const fs::path& p) {
  std::vector<std::vector<std::string>> rows;
  std::string text = read_file(p.string()), field;
  std::vector<std::string> row;
  bool q = false;
  for (size_t i = 0; i < text.size(); ++i) {
    char c = text[i];
    if (q) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') field += '"', ++i;
      else if (c == '"') q = false;
      else field += c;
    } else if (c == '"') {
      q = true;
    } else if (c == ',') {
      row.push_back(field), field.clear();
    } else if (c == '\n') {
      row.push_back(field), field.clear();
      rows.push_back(row), row.clear();
    } else {
      field += c;
    }
  }
  return rows;
}

double csv_num(const std::string& s) { return s.empty() ? std::nan("") : std::stod(s); }
void expect_same(const json& page, const std::string& csv, const std::string& what) {
  const double c = csv_num(csv);
  if (std::isnan(c)) {
    EXPECT_TRUE(page.is_null()) << what << ": page " << page << ", csv empty";
  } else {
    ASSERT_TRUE(page.is_number()) << what << ": page " << page << ", csv " << csv;
    EXPECT_NEAR(page.get<double>(), c, 1e-9 * std::max(1.0, std::fabs(c))) << what;
  }
}

// The page's table and summary equal scenes.csv and summary.json of the same run.
void check_against_csv(const json& d, size_t agent, const fs::path& eval_dir) {
  const auto rows = read_csv(eval_dir / "scenes.csv");
  const auto& hdr = rows.at(0);
  const json& a = d["agents"][agent];
  ASSERT_EQ(rows.size() - 1, d["scenes"]["token"].size());
  for (size_t i = 1; i < rows.size(); ++i) {
    const size_t k = i - 1;
    EXPECT_EQ(d["scenes"]["token"][k], rows[i][0]);
    EXPECT_EQ(a["valid"][k].get<int>(), std::stoi(rows[i][2])) << rows[i][0];
    for (size_t c = 3; c < hdr.size(); ++c) {
      const std::string& h = hdr[c];
      const std::string what = rows[i][0] + " " + h;
      if (h == "PDMS" || h == "EPDMS") expect_same(a["score"][k], rows[i][c], what);
      else if (h.rfind("pdm_closed_", 0) == 0) expect_same(a["pdm"][k], rows[i][c], what);
      else if (h == "ep_raw_m") expect_same(a["ep_raw"][k], rows[i][c], what);
      else if (h == "reasons") {
        if (rows[i][2] == "0") continue;  // invalid: the reason is the error
        // Every metric the CSV gives a reason for is marked failed on the page, and vice versa.
        std::set<std::string> csv_names;
        for (size_t p = 0; p < rows[i][c].size();) {
          const size_t e = rows[i][c].find('=', p);
          if (e == std::string::npos) break;
          csv_names.insert(rows[i][c].substr(p, e - p));
          const size_t nx = rows[i][c].find("; ", e);
          p = nx == std::string::npos ? rows[i][c].size() : nx + 2;
        }
        const auto& names = d["metrics"];
        for (size_t m = 0; m < names.size(); ++m) {
          const std::string name = names[m];
          const bool csv_failed = csv_names.count(name) > 0;
          const bool page_failed = (a["failed"][k].get<int>() >> m) & 1;
          if (name == "DDC" && d["score_name"] == "PDMS") continue;  // v1 CSV only names DDC = 0
          EXPECT_EQ(csv_failed, page_failed) << what << " " << name << ": " << rows[i][c];
        }
      } else {
        expect_same(a["m"][h][k], rows[i][c], what);
      }
    }
  }
  const json s = json::parse(read_file((eval_dir / "summary.json").string()));
  const json& ps = a["summary"];
  EXPECT_NEAR(ps["score"].get<double>(), s["score"].get<double>(), 1e-12);
  EXPECT_EQ(ps["valid"], s["valid_scenes"]);
  EXPECT_EQ(ps["invalid"], s["invalid_scenes"]);
  for (auto& [m, v] : s["metrics"].items()) {
    if (v.is_null()) EXPECT_TRUE(ps["metrics"][m].is_null()) << m;
    else EXPECT_NEAR(ps["metrics"][m].get<double>(), v.get<double>(), 1e-12) << m;
  }
}

eval::AgentFn case_agent() {
  return [](const scene::Scene& s, const eval::SceneScorer&) { return s.trajectory; };
}

}  // namespace

TEST(ReportFailures, WordsAndTimeOrder) {
  eval::MetricRow r;
  r.nc = 0.0, r.collision_step = 23, r.collision_token = "7", r.collision_kind = "active_front";
  r.dac = 0.0, r.dac_step = 31, r.dac_corner = 3;
  r.ttc = 0.0, r.ttc_step = 18, r.ttc_token = "ped0";
  r.ep = 0.0;
  auto f = report::failures(r, eval::ScorerVersion::V1_1, nullptr, nullptr);
  ASSERT_EQ(f.size(), 4u);
  EXPECT_EQ(f[0].metric, "TTC");  // 1.8 s, first in time
  EXPECT_EQ(f[0].text, "time to collision under 0.9 s to ped0 at 1.8 s");
  EXPECT_EQ(f[1].metric, "NC");
  EXPECT_EQ(f[1].text, "at-fault collision with 7 at 2.3 s (with ego's front)");
  EXPECT_EQ(f[2].text, "left the drivable area at 3.1 s (front-right corner)");
  EXPECT_EQ(f[3].metric, "EP");  // no step: last
  eval::MetricRow ok;
  EXPECT_TRUE(report::failures(ok, eval::ScorerVersion::V1_1, nullptr, nullptr).empty());
  ok.ep = 0.4;  // partial progress is a score, not a failure
  EXPECT_TRUE(report::failures(ok, eval::ScorerVersion::V1_1, nullptr, nullptr).empty());
}

// Golden NAVSIM cases through the real scorer: page == scenes.csv / summary.json, failure words
// name the object and recover the TTC horizon, every case has a BEV.
TEST(Report, GoldenCasesEqualCsvAndSummary) {
  const std::string dir = std::string(PRIX_FIXTURES_DIR) + "/golden/navsim-v1.1";
  std::vector<eval::NavsimCase> cases;
  for (auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".json" && eval::case_file_format(e.path().string()) == "navsim-case/1")
      for (auto& c : eval::read_navsim_cases(e.path().string())) cases.push_back(std::move(c));
  std::sort(cases.begin(), cases.end(), [](auto& a, auto& b) { return a.scene.token < b.scene.token; });
  ASSERT_GE(cases.size(), 5u);
  eval::RunOptions opt;
  opt.progress = false, opt.worst_pngs = 0;
  auto res = eval::score_scenes(cases.size(), [&](size_t i) { return cases[i].scene; }, case_agent(), opt);
  const fs::path out = temp_dir("golden");
  eval::write_navsim_report(out.string(), res, opt, {{"agent", "case"}}, 1.0);
  report::ReportInput in;
  in.title = "golden";
  in.agents = {{"case", &res, case_agent()}};
  in.load_scene = [&](size_t i) { return cases[i].scene; };
  report::ReportOptions ro;
  ro.worst_images = 3, ro.sample_images = 100;
  auto st = report::write_html_report(out.string(), in, ro);
  EXPECT_EQ(st.picture_scenes, cases.size());
  EXPECT_TRUE(st.warnings.empty()) << st.warnings.front();
  const json d = page_data(out / "report.html");
  check_against_csv(d, 0, out);
  bool saw_ttc = false, saw_collision = false;
  for (size_t i = 0; i < cases.size(); ++i) {
    const json& det = d["details"][std::to_string(i)];
    ASSERT_TRUE(det.contains("bev")) << det.dump().substr(0, 200);
    EXPECT_FALSE(det["bev"]["map"].empty());
    EXPECT_EQ(det["bev"]["pdm"].size(), 41u);
    EXPECT_EQ(det["bev"]["agents"][0]["plan"].size(), 8u);
    EXPECT_EQ(det["bev"]["agents"][0]["plan_source"], "planned");
    const std::string reason = d["agents"][0]["reason"][i];
    if (reason.rfind("TTC: TTC ", 0) == 0) {
      saw_ttc = true;
      EXPECT_TRUE(std::regex_search(reason, std::regex("^TTC: TTC 0\\.[0369] s to [a-z ]+ \\S+ at \\d+\\.\\d s$"))) << reason;
    }
    for (auto& f : det["bev"]["agents"][0]["failures"])
      if (f["m"] == "NC") {
        saw_collision = true;
        EXPECT_TRUE(std::regex_search(f["text"].get<std::string>(), std::regex("^at-fault collision with [a-z ]+ \\S+ at \\d+\\.\\d s")))
            << f["text"];
        EXPECT_TRUE(f.contains("ego") && f.contains("obj")) << f;  // where: the ego box and the object at that step
      }
  }
  EXPECT_TRUE(saw_ttc);
  EXPECT_TRUE(saw_collision);
  fs::remove_all(out);
}

// A small generated world scored by three agents: the multi-agent page the browser test drives
// (PRIX_REPORT_OUT keeps it), camera images written and the plans projected into them.
TEST(Report, WorldMultiAgentWithImagesAndCharts) {
  const char* keep = std::getenv("PRIX_REPORT_OUT");
  const fs::path out = keep ? fs::path(keep) : temp_dir("world");
  const fs::path world = out / "world";
  fs::remove_all(world);
  auto wc = world::load_world_config(std::string(PRIX_SOURCE_DIR) + "/configs/world/default.yaml");
  world::DatasetOptions wo;
  wo.out = world.string(), wo.scenes = 16, wo.seed = 5, wo.progress = false;
  world::generate_dataset(wc, wo);
  scene::FolderSource src(world.string());
  auto ids = src.tokens("train");
  ASSERT_GE(ids.size(), 8u);
  ids.resize(8);
  std::vector<report::SceneInfo> info(ids.size());
  eval::RunOptions opt;
  opt.progress = false, opt.worst_pngs = 0;
  const std::vector<std::pair<std::string, eval::AgentFn>> agents = {
      {"constant-velocity", [](const scene::Scene& s, const eval::SceneScorer&) { return eval::constant_velocity_trajectory(s); }},
      {"expert", [](const scene::Scene& s, const eval::SceneScorer&) { return eval::expert_trajectory(s); }},
      {"pdm-closed", [](const scene::Scene&, const eval::SceneScorer& sc) { return eval::pdm_closed_trajectory(sc); }}};
  std::vector<std::vector<eval::SceneResult>> res;
  for (auto& [name, fn] : agents) {
    res.push_back(eval::score_scenes(ids.size(), [&](size_t i) {
      auto s = src.load(ids[i], false);
      info[i] = {s.scenario, s.weather};
      return s;
    }, fn, opt));
    eval::write_navsim_report((out / "eval" / name).string(), res.back(), opt, {{"agent", name}}, 1.0);
  }
  // A training run folder as the trainer writes it.
  const fs::path run = out / "run";
  fs::create_directories(run);
  write_file_atomic((run / "metrics.csv").string(), "epoch,step,lr,samples_per_s,loss,trajectory\n0,5,0.001,7,331.8,23.3\n0,10,0.001,7,262.1,18.1\n1,15,0.001,7,200.5,0\n");
  write_file_atomic((run / "validation.csv").string(), "epoch,PDMS,NC,DAC,TTC,EP,C,scenes\n1,0.5,0.9,0.8,0.7,0.6,1,8\n2,0.625,0.9,0.9,0.8,0.6,1,8\n");
  report::ReportInput in;
  in.title = "prix demo";
  in.meta = {{"dataset", src.name()}, {"split", "train"}, {"seed", "5"}};
  for (size_t a = 0; a < agents.size(); ++a) in.agents.push_back({agents[a].first, &res[a], agents[a].second});
  in.scenes = info;
  in.load_scene = [&](size_t i) { return src.load(ids[i], true); };
  in.charts = report::training_charts(run.string(), "prix-tiny");
  ASSERT_EQ(in.charts.size(), 2u);
  EXPECT_EQ(in.charts[0].series.size(), 2u);  // loss, trajectory (epoch, lr, samples_per_s left out)
  EXPECT_DOUBLE_EQ(in.charts[1].series[0].points[1].second, 62.5);  // PDMS on 0-100
  report::ReportOptions ro;
  ro.worst_images = 3, ro.sample_images = 2, ro.seed = 1;
  auto st = report::write_html_report(out.string(), in, ro);
  EXPECT_EQ(st.picture_scenes, 5u);
  EXPECT_EQ(st.images, 15u);
  const json d = page_data(out / "report.html");
  for (size_t a = 0; a < agents.size(); ++a) check_against_csv(d, a, out / "eval" / agents[a].first);
  EXPECT_EQ(d["charts"][0]["series"][1]["p"].size(), 2u);  // log y: the 0 loss is dropped
  int with_lines = 0;
  for (auto& [k, det] : d["details"].items()) {
    ASSERT_EQ(det["cameras"].size(), 3u);
    for (auto& c : det["cameras"]) {
      EXPECT_TRUE(fs::exists(out / c["src"].get<std::string>())) << c["src"];
      for (auto& [name, lines] : c["lines"].items())
        for (auto& l : lines)
          for (auto& p : l) {
            EXPECT_GT(p[0].get<double>(), -c["w"].get<double>());
            EXPECT_LT(p[1].get<double>(), 2 * c["h"].get<double>());
          }
      if (c["name"] == "cam_f0" && !c["lines"]["expert"].empty()) ++with_lines;
    }
    EXPECT_EQ(det["bev"]["agents"].size(), 3u);
  }
  EXPECT_GE(with_lines, 3);  // the expert's future is in front of the car in most scenes
  // Worst scenes are the lowest constant-velocity scores.
  std::vector<double> cv;
  for (auto& r : res[0]) cv.push_back(r.row.score);
  std::vector<double> sorted = cv;
  std::sort(sorted.begin(), sorted.end());
  int worst = 0;
  for (auto& [k, det] : d["details"].items())
    if (det["worst"].get<bool>()) {
      ++worst;
      EXPECT_LE(cv[std::stoul(k)], sorted[2]);
    }
  EXPECT_EQ(worst, 3);
  if (!keep) fs::remove_all(out);
}

// NaN scores, invalid scenes, a scene that cannot be loaded, results without scorers: the page
// is still written and says n/a.
TEST(Report, BadInputStillRenders) {
  std::vector<eval::SceneResult> res(4);
  for (size_t i = 0; i < res.size(); ++i) res[i].token = "t" + std::to_string(i), res[i].name = "kind<b>";
  res[0].valid = true, res[0].row.score = std::nan(""), res[0].row.ep = std::nan("");
  res[1].valid = false, res[1].error = "missing </script> trajectory";
  res[2].valid = true, res[2].row.score = 0.25;
  res[3].valid = true, res[3].row.score = 1.0;
  report::ReportInput in;
  in.title = "bad <input>";
  in.agents = {{"a", &res, nullptr}};
  in.load_scene = [](size_t i) -> scene::Scene { throw Error("scene " + std::to_string(i) + " is gone"); };
  const fs::path out = temp_dir("bad");
  auto st = report::write_html_report(out.string(), in, {});
  EXPECT_EQ(st.picture_scenes, 4u);
  EXPECT_EQ(st.images, 0u);
  const std::string html = read_file((out / "report.html").string());
  EXPECT_EQ(html.find("</script> trajectory"), std::string::npos);  // escaped inside the JSON
  EXPECT_NE(html.find("<title>bad &lt;input&gt;</title>"), std::string::npos);
  const json d = page_data(out / "report.html");
  EXPECT_TRUE(d["agents"][0]["score"][0].is_null());
  EXPECT_TRUE(d["agents"][0]["m"]["EP"][0].is_null());
  EXPECT_EQ(d["agents"][0]["reason"][1], "invalid: missing </script> trajectory");
  EXPECT_NEAR(d["agents"][0]["summary"]["metrics"]["NC"].get<double>(), 1.0, 1e-12);
  for (auto& [k, det] : d["details"].items()) EXPECT_TRUE(det.contains("error")) << det;
  // Agents of different sizes are an input error.
  std::vector<eval::SceneResult> other(2);
  in.agents.push_back({"b", &other, nullptr});
  EXPECT_THROW(report::write_html_report(out.string(), in, {}), Error);
  fs::remove_all(out);
}

// navtest's size: 12,000 scenes x 4 agents with 50 picture scenes stays well under 20 MB.
// PRIX_REPORT_BIG_OUT keeps the page for bench/report_size.sh (browser load time).
TEST(Report, TwelveThousandScenesStaySmall) {
  const fs::path work = temp_dir("big");
  const fs::path world = work / "world";
  auto wc = world::load_world_config(std::string(PRIX_SOURCE_DIR) + "/configs/world/default.yaml");
  world::DatasetOptions wo;
  wo.out = world.string(), wo.scenes = 12, wo.seed = 9, wo.progress = false;
  world::generate_dataset(wc, wo);
  scene::FolderSource src(world.string());
  std::vector<std::string> ids;
  for (auto& sp : {"train", "val", "test"})
    for (auto& t : src.tokens(sp)) ids.push_back(t);
  // Real scored rows of the small world, repeated with random sub-scores up to 12,000 scenes.
  eval::RunOptions opt;
  opt.progress = false;
  auto base = eval::score_scenes(ids.size(), [&](size_t i) { return src.load(ids[i], false); },
                                 [](const scene::Scene& s, const eval::SceneScorer&) { return eval::constant_velocity_trajectory(s); }, opt);
  const size_t n = 12000;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  const std::vector<std::string> names = {"prix-tiny", "ego-status-mlp", "constant-velocity", "expert"};
  std::vector<std::vector<eval::SceneResult>> res(names.size(), std::vector<eval::SceneResult>(n));
  std::vector<report::SceneInfo> info(n);
  for (size_t a = 0; a < names.size(); ++a)
    for (size_t i = 0; i < n; ++i) {
      auto& r = res[a][i];
      r = base[i % base.size()];
      char tok[17];
      std::snprintf(tok, sizeof tok, "%016zx", i * 2654435761u);
      r.token = tok;
      r.row.nc = u(rng) < 0.05 ? 0.0 : 1.0;
      if (r.row.nc == 0.0) r.row.collision_step = 12, r.row.collision_token = "veh_3", r.row.collision_kind = "active_front";
      r.row.ttc = u(rng) < 0.1 ? 0.0 : 1.0;
      if (r.row.ttc == 0.0) r.row.ttc_step = 7, r.row.ttc_token = "veh_2";
      r.row.ep = u(rng);
      r.row.score = r.row.nc * (5 * r.row.ep + 5 * r.row.ttc + 2) / 12;
      if (a == 0) info[i] = {r.name, i % 3 ? "clear" : "rain"};
    }
  report::ReportInput in;
  in.title = "prix eval";
  in.meta = {{"dataset", "synthetic 12,000 rows"}, {"split", "navtest-sized"}};
  for (size_t a = 0; a < names.size(); ++a) in.agents.push_back({names[a], &res[a], nullptr});
  in.scenes = info;
  in.load_scene = [&](size_t i) { return src.load(ids[i % ids.size()], true); };
  const char* keep = std::getenv("PRIX_REPORT_BIG_OUT");
  const fs::path out = keep ? fs::path(keep) : work / "report";
  auto t0 = std::chrono::steady_clock::now();
  auto st = report::write_html_report(out.string(), in, {});
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("12,000 scenes x 4 agents: report.html %.2f MB, %zu picture scenes, %zu images, written in %.1f s\n",
              st.html_bytes / 1e6, st.picture_scenes, st.images, secs);
  EXPECT_EQ(st.picture_scenes, 50u);
  EXPECT_EQ(st.images, 150u);
  EXPECT_LT(st.html_bytes, 20u * 1000 * 1000);
  const json d = page_data(out / "report.html");
  EXPECT_EQ(d["scenes"]["token"].size(), n);
  fs::remove_all(work);
}

// Names an attacker picks (issue 35): tokens and agent names that end or re-mode the <script>
// element holding the data ("<!--<script>" blanked the page), line separators JS once treated as
// line ends, markup that runs script if inserted unescaped, and a template placeholder. The page
// keeps every row: the data between the tags parses back to exactly these names, and holds none
// of '<', '>', '&', U+2028, U+2029 raw. PRIX_REPORT_HOSTILE_OUT keeps the page for the browser
// test (tests/browser/report_test.js), which checks that it renders every row and runs nothing.
TEST(Report, HostileNamesKeepEveryRow) {
  const std::vector<std::string> tokens = {
      "<!--<script>", "</script><script>window.__pwned=1</script>", "a\u2028b\u2029c", "<img src=x onerror=\"window.__pwned=2\">",
      "{{DATA}}", "&amp;&lt;x", "]]></title>", "plain0123456789", "<!--", "'\"><svg onload=window.__pwned=4>"};
  const std::vector<std::string> agents = {"agent<!--<script>", "</script><img src=x onerror=window.__pwned=3>"};
  std::vector<std::vector<eval::SceneResult>> res(agents.size(), std::vector<eval::SceneResult>(tokens.size()));
  for (size_t a = 0; a < agents.size(); ++a)
    for (size_t i = 0; i < tokens.size(); ++i) {
      auto& r = res[a][i];
      r.token = tokens[i], r.name = i % 2 ? "kind</script>" : "kind<!--", r.valid = i != 3;
      if (!r.valid) r.error = "trajectory file '</script><!--' has none";
      r.row.score = 0.05 + 0.09 * i + 0.01 * a;
    }
  report::ReportInput in;
  in.title = "prix eval </script><!--<script>";
  in.meta = {{"agent", agents[1]}, {"dataset", "world:<!--<script>"}};
  for (size_t a = 0; a < agents.size(); ++a) in.agents.push_back({agents[a], &res[a], nullptr});
  in.load_scene = [](size_t i) -> scene::Scene { throw Error("no scene </script> " + std::to_string(i)); };
  const char* keep = std::getenv("PRIX_REPORT_HOSTILE_OUT");
  const fs::path out = keep ? fs::path(keep) : temp_dir("hostile");
  report::write_html_report(out.string(), in, {});
  const std::string html = read_file((out / "report.html").string());
  const std::string open = "<script id=\"prix-data\" type=\"application/json\">";
  const size_t a = html.find(open);
  ASSERT_NE(a, std::string::npos);
  const size_t b = html.find("</script>", a);
  const std::string data = html.substr(a + open.size(), b - a - open.size());
  for (const char* raw : {"<", ">", "&", "\u2028", "\u2029"}) EXPECT_EQ(data.find(raw), std::string::npos) << raw;
  // The page after the data is the template's: the renderer script follows the data element.
  EXPECT_EQ(html.compare(b, 9 + 9, "</script>\n<script>"), 0) << html.substr(b, 40);
  EXPECT_EQ(html.find("<title>prix eval &lt;/script&gt;&lt;!--&lt;script&gt;"), html.find("<title>"));
  const json d = json::parse(data);
  EXPECT_EQ(d["scenes"]["token"].get<std::vector<std::string>>(), tokens);
  ASSERT_EQ(d["agents"].size(), agents.size());
  for (size_t k = 0; k < agents.size(); ++k) EXPECT_EQ(d["agents"][k]["name"], agents[k]);
  if (!keep) fs::remove_all(out);
}

TEST(Report, JsonForScriptEscapesOnlyWhatHtmlReads) {
  EXPECT_EQ(report::json_for_script(R"({"a":"</script><!--&"})"), R"({"a":"\u003c/script\u003e\u003c!--\u0026"})");
  EXPECT_EQ(report::json_for_script("[\"\u2028\u2029\xe2\x80\xa7\"]"), "[\"\\u2028\\u2029\xe2\x80\xa7\"]");  // U+2027 stays
  const json j = {{"k", "<>&\u2028\u2029 \u00e9"}};
  EXPECT_EQ(json::parse(report::json_for_script(j.dump())), j);
}
