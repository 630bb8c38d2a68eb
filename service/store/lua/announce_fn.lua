-- A fragment (not a script by itself), read by end.lua.
-- Defines announce(feed, count, event, data, kept, ttl): appends an event to a client's
--   feed (a stream, ids 0-n from the counter count, a string), keeping about the latest
--   kept, both keys for ttl seconds. Returns the event's number.

local function announce(feed, count, event, data, kept, ttl)
  local n = redis.call('INCR', count)
  redis.call('XADD', feed, 'MAXLEN', '~', kept, '0-' .. n, 'e', event, 'd', data)
  redis.call('EXPIRE', feed, ttl)
  redis.call('EXPIRE', count, ttl)
  return n
end
