// `prix train` end to end on a small generated world: the run folder a user expects, weights
// that `prix eval --agent checkpoint:` scores, and clear errors for bad recipes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <unistd.h>

#include "../common/run_command.h"
#include "../common/scratch.h"

namespace fs = std::filesystem;

namespace {
prix::test_support::CommandResult sh(const std::string& cmd) { return prix::test_support::run_command(cmd); }
}  // namespace

TEST(TrainCli, TrainsScoresAndRejectsBadRecipes) {
  const fs::path dir = fs::path(prix::test_support::scratch_path("train_cli"));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string bin = PRIX_BINARY;
  auto g = sh(bin + " world generate --no-progress --config " PRIX_SOURCE_DIR "/configs/world/default.yaml --scenes 30 --seed 2 --out " +
              (dir / "world").string());
  ASSERT_EQ(g.code, 0) << g.out;
  auto a = sh(bin + " anchors --data " + (dir / "world").string() + " --split train --k 20 --seed 0 --out " + (dir / "a.safetensors").string());
  ASSERT_EQ(a.code, 0) << a.out;
  {
    std::ofstream r(dir / "recipe.yaml");
    r << "epochs: 2\nbatch_size: 4\nval_every_epochs: 2\nmax_steps_per_epoch: 2\nlog_every_steps: 1\nanchors: " << (dir / "a.safetensors").string()
      << "\nschedule: {type: constant}\ndata: {num_workers: 1, feature_cache: " << (dir / "cache").string() << "}\n";
  }
  const std::string run = (dir / "run").string();
  auto t = sh(bin + " train --model prix-tiny --train " + (dir / "recipe.yaml").string() + " --data " + (dir / "world").string() + " --out " + run +
              " --seed 3 --threads 1");
  ASSERT_EQ(t.code, 0) << t.out;
  for (auto f : {"train_config.yaml", "model_config.yaml", "metrics.csv", "loss_curves.png", "validation.csv", "checkpoints/final.safetensors",
                 "checkpoints/latest"})
    EXPECT_TRUE(fs::exists(fs::path(run) / f)) << f;
  // The effective recipe records the seed given on the command line.
  std::ifstream eff(fs::path(run) / "train_config.yaml");
  std::string all((std::istreambuf_iterator<char>(eff)), {});
  EXPECT_NE(all.find("seed: 3"), std::string::npos) << all;
  // The feature cache was filled (train + val scenes).
  EXPECT_TRUE(fs::exists(dir / "cache"));
  auto e = sh(bin + " eval --no-progress --data " + (dir / "world").string() + " --split val --metric pdms --agent checkpoint:" + run +
              "/checkpoints/final.safetensors --out " + (dir / "report").string());
  ASSERT_EQ(e.code, 0) << e.out;
  EXPECT_TRUE(fs::exists(dir / "report" / "summary.json"));
  // Two scoring paths that must agree: the trainer's validation PDMS at its last epoch (the
  // weights final.safetensors holds) and `prix eval` of that checkpoint on the same split.
  {
    std::ifstream v(fs::path(run) / "validation.csv");
    std::string line, last;
    while (std::getline(v, line))
      if (!line.empty()) last = line;
    ASSERT_EQ(last.rfind("2,", 0), 0u) << last;  // epoch 2
    const double val_pdms = std::stod(last.substr(2, last.find(',', 2) - 2));
    std::ifstream sj(dir / "report" / "summary.json");
    std::string js((std::istreambuf_iterator<char>(sj)), {});
    const size_t at = js.find("\"PDMS\": ");
    ASSERT_NE(at, std::string::npos) << js;
    const double eval_pdms = std::stod(js.substr(at + 8));
    EXPECT_NEAR(val_pdms, eval_pdms, 1e-6) << "validation.csv " << last << " vs eval " << eval_pdms;
  }
  // mixed_precision: true trains under bf16 autocast (AVX-512 BF16 or not, CPU autocast runs).
  {
    std::ofstream r(dir / "amp.yaml");
    r << "epochs: 1\nbatch_size: 4\nval_every_epochs: 0\nmax_steps_per_epoch: 2\nlog_every_steps: 1\nmixed_precision: true\n"
      << "schedule: {type: constant}\ndata: {num_workers: 1}\n";
  }
  // The anchors given on the command line (the recipe names none): used, said, and kept in the
  // effective recipe.
  auto amp = sh(bin + " train --model prix-tiny --train " + (dir / "amp.yaml").string() + " --data " + (dir / "world").string() +
                " --out " + (dir / "run_amp").string() + " --threads 1 --anchors " + (dir / "a.safetensors").string());
  ASSERT_EQ(amp.code, 0) << amp.out;
  EXPECT_NE(amp.out.find("anchors: " + (dir / "a.safetensors").string() + " (20 trajectories)"), std::string::npos) << amp.out;
  {
    std::ifstream eff2(dir / "run_amp" / "train_config.yaml");
    std::string all2((std::istreambuf_iterator<char>(eff2)), {});
    EXPECT_NE(all2.find((dir / "a.safetensors").string()), std::string::npos) << all2;
  }
  EXPECT_NE(amp.out.find("mixed precision: autocast bf16"), std::string::npos) << amp.out;
  {
    std::ifstream m(dir / "run_amp" / "metrics.csv");
    std::string header, row;
    std::getline(m, header);
    ASSERT_TRUE(std::getline(m, row)) << "no metrics row";
    EXPECT_EQ(row.find("nan"), std::string::npos) << row;
  }
  // Bad recipe: an unknown key is one clear error line naming the file and the key.
  {
    std::ofstream r(dir / "bad.yaml");
    r << "epochs: 10\nlearning_rate: 3\n";
  }
  auto b = sh(bin + " train --model prix-tiny --train " + (dir / "bad.yaml").string() + " --data " + (dir / "world").string() + " --out " +
              (dir / "run2").string());
  EXPECT_NE(b.code, 0);
  EXPECT_NE(b.out.find("bad.yaml: learning_rate: unknown key"), std::string::npos) << b.out;
  // --resume of the finished run is refused (it used to rewrite final.safetensors with epochs 0)
  auto fin = sh(bin + " train --model prix-tiny --train " + (dir / "recipe.yaml").string() + " --data " + (dir / "world").string() +
                " --out " + run + " --seed 3 --threads 1 --resume");
  EXPECT_NE(fin.code, 0);
  EXPECT_NE(fin.out.find("already finished"), std::string::npos) << fin.out;
  // --resume with another recipe is refused without --force
  fs::remove(fs::path(run) / "checkpoints/final.safetensors");
  auto changed = sh(bin + " train --model prix-tiny --train " + (dir / "recipe.yaml").string() + " --data " + (dir / "world").string() +
                    " --out " + run + " --seed 4 --threads 1 --resume");
  EXPECT_NE(changed.code, 0);
  EXPECT_NE(changed.out.find("pass --force"), std::string::npos) << changed.out;
  // a run folder held by a live process is refused, naming the process
  {
    std::ofstream l(fs::path(run) / ".lock");
    l << ::getpid() << "\n";
  }
  auto locked = sh(bin + " train --model prix-tiny --train " + (dir / "recipe.yaml").string() + " --data " + (dir / "world").string() +
                   " --out " + run + " --seed 3 --threads 1 --resume");
  EXPECT_NE(locked.code, 0);
  EXPECT_NE(locked.out.find("in use by process " + std::to_string(::getpid())), std::string::npos) << locked.out;
  fs::remove(fs::path(run) / ".lock");
  // --epochs below the recipe's warm-up is a smoke run that says so (issue 35: it was refused);
  // eps 0 fails before any work, naming the problem
  {
    std::ofstream r(dir / "warm.yaml");
    r << "epochs: 4\nschedule: {type: warmup_cos, warmup_epochs: 2}\n";
    std::ofstream e(dir / "eps.yaml");
    e << "epochs: 2\noptimizer: {eps: 0}\n";
  }
  auto warm = sh(bin + " train --model prix-tiny --train " + (dir / "warm.yaml").string() + " --data " + (dir / "world").string() +
                 " --out " + (dir / "run3").string() + " --epochs 1");
  EXPECT_EQ(warm.code, 0) << warm.out;
  EXPECT_NE(warm.out.find("train: --epochs 1: a one-epoch smoke run: no warm-up (the recipe's is 2 epoch(s)), constant learning "
                          "rate at the recipe's base"),
            std::string::npos)
      << warm.out;
  EXPECT_TRUE(fs::exists(dir / "run3" / "checkpoints" / "final.safetensors")) << warm.out;
  auto eps = sh(bin + " train --model prix-tiny --train " + (dir / "eps.yaml").string() + " --data " + (dir / "world").string() +
                " --out " + (dir / "run4").string());
  EXPECT_NE(eps.code, 0);
  EXPECT_NE(eps.out.find("eps: must be > 0"), std::string::npos) << eps.out;
  auto neg = sh(bin + " train --model prix-tiny --train " + (dir / "recipe.yaml").string() + " --data " + (dir / "world").string() +
                " --out " + (dir / "run5").string() + " --epochs -5");
  EXPECT_NE(neg.code, 0);
  auto threads = sh(bin + " train --model prix-tiny --train " + (dir / "recipe.yaml").string() + " --data " + (dir / "world").string() +
                    " --out " + (dir / "run6").string() + " --threads 1000000");
  EXPECT_NE(threads.code, 0);
  EXPECT_NE(threads.out.find("--threads 1000000 is outside"), std::string::npos) << threads.out;
  fs::remove_all(dir);
}
