#!/usr/bin/env bash
# The Python packages the GPU check needs beyond what a bare CUDA machine with PyTorch holds, as
# wheels for its Python (3.12, x86-64), at the versions this checkout pins (constraints.txt).
# Run here, where PyPI is reachable; they land in .whl/ (ignored by git), which the device call carries.
# About 31 MB: with the checkout (about 27 MB) inside the 64 MiB a device call takes. mujoco-studio
# (its viewer, 8.5 MB) is left out: physics runs without it.
#   bash benchmarks/gpu/wheels.sh [PYTHON_VERSION]
set -euo pipefail
cd "$(dirname "$0")/../.."
py="${1:-3.12}"
grep -qx '/.whl/' .git/info/exclude 2>/dev/null || echo '/.whl/' >> .git/info/exclude
pin() { grep -i "^$1==" constraints.txt | head -1; }
pkgs=(
  "$(pin gymnasium)" "farama-notifications==0.0.6" "$(pin ale-py)" "$(pin pydantic)" "pydantic-core==2.50.5"
  "annotated-types==0.8.0" "typing-inspection==0.4.5" "$(pin mujoco)" "mujoco-core==4.0.1"
  "glfw==2.11.1" "pyopengl==4.0.0" "$(pin stable-baselines3)" "$(pin minigrid)"
  "$(pin minatar)" "$(pin pygame-ce)" "$(pin pytest-timeout)"
)
rm -rf .whl && mkdir -p .whl
plats=()
for n in 17 27 28 31 34 35 39; do plats+=(--platform "manylinux_2_${n}_x86_64"); done
for p in "${pkgs[@]}"; do
  python3 -m pip download -q --no-deps --only-binary=:all: --python-version "$py" --implementation cp \
    "${plats[@]}" --platform manylinux2014_x86_64 --platform manylinux1_x86_64 -d .whl "$p" \
    || python3 -m pip download -q --no-deps --only-binary=:all: -d .whl "$p"  # pure-Python ones
done
du -sh .whl
ls .whl
