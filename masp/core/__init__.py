"""The contracts every layer of masp shares: the policy contract and episode loop, reading users' files without
unpickling, output folders, validation, YAML and strict JSON, extras. Nothing here imports the rest of masp."""
