# Benchmarks are scripts that run our tools and their peers side by side in one
# run (bench/README.md); nothing to compile yet.
