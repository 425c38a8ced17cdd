#!/usr/bin/env bash
# Gradescope runs this once, as root, when it builds the autograder's image (Ubuntu): the
# system packages the kit's sandbox uses, and the kit in its own virtualenv, installed from
# the copy in this zip (no other download of the kit). The virtualenv lives outside
# $ROOT/source so that the sandboxed student code can run its Python while source/ stays
# root's only.
set -euo pipefail

ROOT="${AUTOGRADER_ROOT:-/autograder}"
VENV="${OCCUGRID_VENV:-/opt/occugrid}"

export DEBIAN_FRONTEND=noninteractive
apt-get update
# bubblewrap: the sandbox's namespaces; util-linux: setpriv and prlimit (drop the uid, limits)
apt-get install -y --no-install-recommends python3 python3-venv python3-pip bubblewrap util-linux

python3 -m venv "$VENV"
"$VENV/bin/pip" install --no-cache-dir "$ROOT/source/kit"
chmod -R a+rX "$VENV"
"$VENV/bin/python" -c "import occugrid, grader.gradescope; print('occugrid', occugrid.__version__)"
