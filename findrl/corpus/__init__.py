"""The annotated Find-task corpus: schema, JSONL I/O, the synthetic generator, augmentation."""
