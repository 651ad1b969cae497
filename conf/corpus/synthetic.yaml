# findrl's synthetic human-human corpus (findrl.corpus.generator), with augmentation.
defaults:
  - schema_corpus
  - _self_
source: synthetic
seed: ${seed}
