"""i2x-rt scene data: SUMO generation, V2X-Seq-schema export, loaders."""
