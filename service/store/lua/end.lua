-- END: a job's final event, its retention and its feed event in one step (RedisJobStore.end);
--   after append_fn.lua, retire_fn.lua, announce_fn.lua.
-- KEYS: [1] the job's hash, [2] its events, [3] the set of kept jobs, [4] the client's feed,
--   [5] the feed's counter.
-- ARGV: [1] event, [2] data; retire's [3] ttl (ms), [4] most, [5] now, [6] id, [7] jobs
--   prefix, [8] listings prefix, [9] prune; [10] the feed's event ('' for none), [11] its
--   data, [12] kept, [13] ttl (s); [14] this end's token; [15] a last progress event's
--   data ('' for none), [16] the byte cap it is appended under; [17..] the fields.
-- Returns: the final event's number, or 0 if the log was closed by another end or the job
--   is gone.

if ARGV[15] ~= '' then
  append(KEYS[1], KEYS[2], 'progress', ARGV[15], false, ARGV[16], #ARGV + 1)
end
local n = append(KEYS[1], KEYS[2], ARGV[1], ARGV[2], true, 0, 17)
if n == 0 then
  -- redis-py resends a script whose reply timed out: the end that closed the log hears its
  -- own event's number again, so that its caller still counts the job as its own.
  if redis.call('HGET', KEYS[1], 'end_token') == ARGV[14] then
    return tonumber(redis.call('HGET', KEYS[1], 'events'))
  end
  return 0
end
redis.call('HSET', KEYS[1], 'end_token', ARGV[14])
retire(KEYS[1], KEYS[2], KEYS[3], unpack(ARGV, 3, 9))
if ARGV[10] ~= '' then announce(KEYS[4], KEYS[5], ARGV[10], ARGV[11], ARGV[12], ARGV[13]) end
return n
