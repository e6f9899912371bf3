# configs/train_scorer_cpu.yaml without the random shapes: the default dataset's 256 training houses and 128
# training objects only. Trained beside it to measure on val what the random shapes add.
base: train_scorer_cpu.yaml
train_sources: ["data/default:train"]
