#!/usr/bin/env perl
# Fails (exit 1) when a public function in the given Rust files returns
# Result<_, String> (crate-private helpers are not checked): library errors
# are typed. Used by .ci/run. The error type is the second top-level
# argument of `Result<...>`, found by matching brackets, so a `String` inside
# the value type (`Result<(T, Vec<String>), E>`) is not mistaken for it.
undef $/; my $bad = 0;
for my $f (@ARGV) {
  open(my $h, '<', $f) or die; my $s = <$h>;
  while ($s =~ /\bpub\s+fn\s[^{;]*?->\s*Result</g) {
    my ($start, $depth, $i, @args, $cur) = (pos($s), 1, pos($s), (), '');
    while ($i < length($s) && $depth > 0) {
      my $c = substr($s, $i, 1);
      if ($c eq '<' || $c eq '(' || $c eq '[') { $depth++; }
      elsif ($c eq '>' || $c eq ')' || $c eq ']') {
        # `->` inside fn types is not a closing bracket.
        unless ($c eq '>' && $i > 0 && substr($s, $i - 1, 1) eq '-') { $depth--; }
      }
      if ($depth == 1 && $c eq ',') { push @args, $cur; $cur = ''; }
      elsif ($depth > 0) { $cur .= $c; }
      $i++;
    }
    push @args, $cur;
    my $err = $args[-1]; $err =~ s/^\s+|\s+$//g;
    if (@args >= 2 && $err =~ /^(std::string::|alloc::string::)?String$/) {
      my $m = substr($s, $start - 40 > 0 ? $start - 40 : 0, $i - $start + 40); $m =~ s/\s+/ /g;
      print "$f: ...$m\n"; $bad = 1;
    }
  }
}
exit $bad;
