# Sourced by env/setup and env/run: where the root of this package list lives.
#
# Each list of packages has its own root, named by a hash of the list, so that a
# changed list builds a new root beside the old one instead of removing a root
# that a running job may still be using. $JOINT_ENV_ROOT names one root instead.
packages_file="$here/packages.txt"
packages=$(grep -v '^\s*#' "$packages_file" | grep -v '^\s*$' | sort | tr '\n' ' ')
stamp_wanted=$(printf '%s' "$packages" | sha256sum | cut -c1-16)
roots=${XDG_CACHE_HOME:-$HOME/.cache}/joint-morphogenesis
root=${JOINT_ENV_ROOT:-$roots/trixie-$stamp_wanted}
