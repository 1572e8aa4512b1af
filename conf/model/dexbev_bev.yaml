# Dex-BEV with the BEV branch only: BEV tokens with their 3D positional embedding, language and proprio tokens.
defaults:
  - dexbev
  - _self_
views: false
