# A validated JSONL corpus, e.g. real annotated data: +corpus=file corpus.path=PATH
defaults:
  - schema_corpus
  - _self_
source: file
path: ???
