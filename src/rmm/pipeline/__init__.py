"""Operations over many CDMs: the batch run over an inbox (`batch`), its state (`state`), the one
event-grouping rule (`events`), the inbox scan (`inbox`), reports for alerting events (`reports`)
and the regression check over fixture CDMs (`regress`)."""
