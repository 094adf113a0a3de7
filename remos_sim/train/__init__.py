"""Training of the ReMoS cascade: losses (Eq. 8-10, App. A), the window data set, the trainer and its
resumable training-state checkpoints."""
