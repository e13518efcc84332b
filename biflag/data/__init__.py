"""The shipped results: finished runs shipped into data/ and read back, checked against their manifests."""
