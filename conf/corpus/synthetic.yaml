# findrl's synthetic human-human corpus (findrl.corpus.generator), with augmentation.
defaults:
  - schema_corpus
  - _self_
source: synthetic
n_trials: 100
seed: ${seed}
augment_ratio: 0.5
