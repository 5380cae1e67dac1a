# (filled in by the learning module work)
