#!/usr/bin/env bash
# Generate the message packages that are not on PyPI (tools/msgs/: tf2_msgs with TFMessage) and install them into
# the venv, with the CMake side of ament/rosidl from the wheels in requirements.txt and the machine's cmake, C/C++
# compiler and make (recipe: ../shared/notes/ros2-wheels.md, last section). Run by `make setup`, which keeps a stamp.
#
#   tools/build_msgs.sh VENV [STAMP]  build and install into VENV, touch STAMP on success; exit 0 (with one line
#                                     saying what to install) and no stamp when the build tools are missing
#   tools/build_msgs.sh --check VENV  only the tool check: exit 0 if present, 2 (and the line) if not
set -euo pipefail

check=
if [ "${1:-}" = --check ]; then check=1; shift; fi
venv=$(cd "${1:?usage: tools/build_msgs.sh [--check] VENV [STAMP]}" && pwd)
stamp=${2:-}
here=$(cd "$(dirname "$0")" && pwd)
source_dir=$here/msgs/tf2_msgs
build_dir=$(cd "$here/.." && pwd)/build/msgs/tf2_msgs
python=$venv/bin/python3

# The build tools: cmake >= 3.21 (the CMakeLists needs the IMPORTED_TARGETS property), C and C++ compilers, make,
# and the Python headers of the venv's interpreter (rosidl_generator_py compiles a C extension).
missing=()
if ! command -v cmake >/dev/null; then missing+=(cmake)
else
    cmake_version=$(cmake --version | sed -n '1s/[^0-9]*\([0-9][0-9.]*\).*/\1/p')
    [ "$(printf '3.21\n%s\n' "$cmake_version" | sort -V | head -n 1)" = 3.21 ] || missing+=("cmake>=3.21 (have $cmake_version)")
fi
command -v "${CC:-cc}" >/dev/null || command -v gcc >/dev/null || missing+=("C compiler")
command -v "${CXX:-c++}" >/dev/null || command -v g++ >/dev/null || missing+=("C++ compiler")
command -v make >/dev/null || missing+=(make)
packages="cmake g++ make"
if ! "$python" -c 'import os, sys, sysconfig; sys.exit(not os.path.isfile(sysconfig.get_paths()["include"] + "/Python.h"))'; then
    py_version=$("$python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
    missing+=("Python $py_version headers")
    packages="$packages python$py_version-dev"
fi
if [ ${#missing[@]} -gt 0 ]; then
    echo "make setup: WARNING: tf2_msgs not generated (no /tf from sim_node): missing $(IFS=,; echo "${missing[*]}" | sed 's/,/, /g'); install with: apt-get install $packages"
    [ -n "$check" ] && exit 2
    exit 0
fi
[ -n "$check" ] && exit 0

# Configure from scratch each time (the CMake cache records one interpreter's paths), build, install into the venv.
# AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH: the wheels' packages live in the venv root; its python3 first on PATH;
# no PYTHONPATH (a sourced ROS install's would bring in other rosidl generators).
start=$(date +%s)
rm -rf "$build_dir"
mkdir -p "$build_dir"
log=$build_dir/build.log
export PATH=$venv/bin:$PATH AMENT_PREFIX_PATH=$venv CMAKE_PREFIX_PATH=$venv
unset PYTHONPATH
if ! { cmake -S "$source_dir" -B "$build_dir" -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
        -DCMAKE_INSTALL_PREFIX="$venv" -DPython3_EXECUTABLE="$python" \
    && cmake --build "$build_dir" -j 2 && cmake --install "$build_dir"; } >"$log" 2>&1; then
    tail -n 30 "$log"
    echo "make setup: building tf2_msgs failed (log above, in full in $log)"
    exit 1
fi
"$python" -c 'from tf2_msgs.msg import TFMessage' || { echo "make setup: tf2_msgs was installed but does not import"; exit 1; }
echo "make setup: generated tf2_msgs (TFMessage) into $1 in $(($(date +%s) - start)) s"
if [ -n "$stamp" ]; then touch "$stamp"; fi
