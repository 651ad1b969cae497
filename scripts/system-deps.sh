#!/usr/bin/env bash
# System packages of the robot side: espeak-ng (speech synthesis, for pyttsx3 and the speech
# tests), flite (a second synthesis engine: the speech bench's other voices, one held out) and
# wordnet-base (the offline synonyms of the DA classifier's augmentation); g++ (torch.compile's
# CPU backend, for agent.dqn.update=compiled and its tests).
# Installs them with apt-get where the machine allows (root, Debian); elsewhere it says what is
# missing and the tests that need them skip with the reason. `make install` runs it.
set -uo pipefail

missing=()
command -v espeak-ng >/dev/null 2>&1 || missing+=(espeak-ng)
command -v flite >/dev/null 2>&1 || missing+=(flite)
[ -f /usr/share/wordnet/index.noun ] || missing+=(wordnet-base)
command -v g++ >/dev/null 2>&1 || missing+=(g++)
# Python's headers: the compiled builds include Python.h (inductor's C++ wrapper, cpp_extension)
python3 -c 'import sysconfig, os, sys; sys.exit(not os.path.isfile(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' 2>/dev/null || missing+=(python3-dev)
[ ${#missing[@]} -eq 0 ] && exit 0

if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    if apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"; then
        exit 0
    fi
fi
echo "warning: could not install ${missing[*]} (needs root and apt-get);" \
    "the speech, synonym and compiled-update tests will skip with the reason" >&2
exit 0
