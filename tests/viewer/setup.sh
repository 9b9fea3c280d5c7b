#!/usr/bin/env bash
# The browser test's set-up (tests/tests/e2e/viewer.rs runs it): where missing,
# installs Debian's chromium (and npm), and puts Foxglove Studio 1.48's prebuilt web app
# into DIR/app: the "browser" bundle (assets/) of the npm package
# @foxglove/studio-base@1.48.0, the last open-source release, with the React 17
# UMD builds it expects as globals. The package ships no index.html:
# tests/viewer/index.html and boot.js (copied in by the test) mount it.
# Idempotent: a second run finds everything in place and does nothing.
#   bash tests/viewer/setup.sh DIR        (the test passes target/viewer)
set -euo pipefail
DIR="$1"
mkdir -p "$DIR"
exec 9>"$DIR/.setup.lock"
flock 9
missing=()
command -v chromium >/dev/null 2>&1 || missing+=(chromium fonts-dejavu-core)
command -v npm >/dev/null 2>&1 || missing+=(npm)
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" != 0 ]; then
    echo "missing: ${missing[*]}; as root: apt-get install ${missing[*]}" >&2
    exit 1
  fi
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi
if [ ! -f "$DIR/app/assets/index.js" ]; then
  rm -rf "$DIR/pack" "$DIR/app.partial"
  mkdir -p "$DIR/pack" "$DIR/app.partial/vendor"
  (cd "$DIR/pack" && npm pack --silent --cache "$DIR/npm-cache" \
    @foxglove/studio-base@1.48.0 react@17.0.2 react-dom@17.0.2 >/dev/null)
  tar xzf "$DIR/pack/foxglove-studio-base-1.48.0.tgz" -C "$DIR/app.partial" --strip-components=1 package/assets
  tar xzf "$DIR/pack/react-17.0.2.tgz" -O package/umd/react.production.min.js \
    > "$DIR/app.partial/vendor/react.production.min.js"
  tar xzf "$DIR/pack/react-dom-17.0.2.tgz" -O package/umd/react-dom.production.min.js \
    > "$DIR/app.partial/vendor/react-dom.production.min.js"
  rm -rf "$DIR/pack" "$DIR/npm-cache" "$DIR/app"
  mv "$DIR/app.partial" "$DIR/app"
fi
echo "viewer ready: $(chromium --version), $DIR/app"
