# @package _global_
# SGM/L proxies with hole filling (Table 3): dense proxies.
defaults:
  - sgml
proxy:
  holefill: true  # dense proxies
