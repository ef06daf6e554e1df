#!/usr/bin/env perl
# Fails (exit 1) when a public function in the given Rust files returns
# Result<_, String> (crate-private helpers are not checked): library errors
# are typed. Used by .ci/run.
undef $/; my $bad = 0;
for my $f (@ARGV) { open(my $h, '<', $f) or die; my $s = <$h>;
  while ($s =~ /\bpub\s+fn\s[^{;]*?->\s*Result<[^{;]*?\bString\s*>/g) { my $m = $&; $m =~ s/\s+/ /g; print "$f: $m\n"; $bad = 1; } }
exit $bad;
