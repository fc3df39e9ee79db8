// Placeholder until the module's sources land; delete when adding the first real .cc.
