#!/usr/bin/env bash
# Installs what the @pytest.mark.browser tests need: Debian's chromium and its matching chromedriver.
# Idempotent: does nothing when both are present. Needs root (CI and the dev machines run as root).
# The python side (selenium) is a dev dependency in pyproject.toml; selenium is pointed at
# /usr/bin/chromedriver explicitly, so it never tries to download a driver or a browser.
set -euo pipefail
if [[ -x /usr/bin/chromium && -x /usr/bin/chromedriver ]]; then
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends chromium chromium-driver fonts-dejavu-core >/dev/null
/usr/bin/chromium --version
