"""Work in progress: CCERReward."""
CCERReward = None
VectorCCERReward = None
