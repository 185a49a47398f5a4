#!/bin/bash
# Checks that #include dependencies point one way (docs/architecture.md): each folder includes only itself
# and the layers listed for it. Prints every violation; exits 1 if there is one. Usage: check_layers.sh [ROOT]
set -u
ROOT="${1:-$(cd "$(dirname "$0")/.." && pwd)}"
cd "$ROOT" || exit 2
# folder: the folders it may include (besides itself)
declare -A ALLOWED=(
  [envs/common]=""
  [envs/mujoco]="envs/common"
  [envs/robot]="envs/common envs/mujoco"
  [motion_data]="envs/common envs/mujoco envs/robot"
  [envs/core]="envs/common"
  [envs/randomization]="envs/common envs/mujoco envs/robot"
  [envs/tasks]="envs/common envs/mujoco envs/robot motion_data envs/core envs/randomization"
  [envs/render]="envs/common envs/mujoco envs/robot"
  [trainer]="envs/common envs/mujoco envs/robot motion_data envs/core envs/randomization envs/tasks envs/render"
)
bad=0
for layer in "${!ALLOWED[@]}"; do
  while IFS= read -r hit; do
    file="${hit%%:*}"
    inc=$(sed -E 's/.*#include "([^"]+)".*/\1/' <<< "${hit#*:}")
    target=$(sed -E 's#^(envs/[a-z_]+|motion_data|trainer)/.*#\1#' <<< "$inc")
    [[ "$target" == "$inc" ]] && continue  # not a project header
    [[ "$target" == "$layer" ]] && continue
    ok=0
    for a in ${ALLOWED[$layer]}; do [[ "$target" == "$a" ]] && ok=1; done
    if [[ $ok == 0 ]]; then
      echo "layer violation: $file includes $inc ($layer may include: ${ALLOWED[$layer]:-nothing else})"
      bad=1
    fi
  done < <(grep -rnE '^#include "' "$layer" --include=*.h --include=*.cc | cut -d: -f1,3-)
done
[[ $bad == 0 ]] && echo "layers: every include points one way"
exit $bad
