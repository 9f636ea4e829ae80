// The layout of a training run folder, in one place: what the trainer writes and the report, the
// demo and `prix eval --agent checkpoint:` read. Paths are relative to the run folder.
//
//   train_config.yaml, model_config.yaml   the effective recipe and model (written once per run)
//   metrics.csv                            epoch, step, lr, samples/s, every loss term (train/loop.h)
//   validation.csv                         epoch, PDMS and its sub-scores on the validation split
//   loss_curves.png, lr.png                drawn from metrics.csv by the verb after training
//   checkpoints/latest                     the name of the newest step checkpoint (resume)
//   checkpoints/step_NNNNNNNNN.safetensors (+ .optim.safetensors), checkpoints/epoch_NNN.safetensors
//   checkpoints/final.safetensors          the trained weights (model config in the metadata)
#pragma once

namespace prix::train::run_folder {

inline constexpr const char* kTrainConfig = "train_config.yaml";
inline constexpr const char* kModelConfig = "model_config.yaml";
inline constexpr const char* kMetrics = "metrics.csv";
inline constexpr const char* kValidation = "validation.csv";
inline constexpr const char* kLossCurves = "loss_curves.png";
inline constexpr const char* kLrCurve = "lr.png";
inline constexpr const char* kCheckpoints = "checkpoints";
inline constexpr const char* kFinalWeights = "checkpoints/final.safetensors";

}  // namespace prix::train::run_folder
