-- A fragment (not a script by itself), read by append.lua and end.lua.
-- Defines append(job, events, event, data, final, cap, at): sets the fields ARGV[at..]
--   (name, JSON value pairs) on the job's hash and appends an event to its log (a stream,
--   ids 0-1, 0-2, ...), unless the log is closed or the job gone. Returns the event's
--   number, or 0 if it was not appended.

local function append(job, events, event, data, final, cap, at)
  if redis.call('EXISTS', job) == 0 then return 0 end
  if redis.call('HGET', job, 'closed') == 'true' then return 0 end
  if #ARGV >= at then redis.call('HSET', job, unpack(ARGV, at)) end
  if not final and redis.call('HGET', job, 'listed') ~= 'true' then return 0 end
  local size = string.len(data)
  local used = tonumber(redis.call('HGET', job, 'bytes') or '0')
  if not final and used + size > tonumber(cap) then return 0 end
  redis.call('HINCRBY', job, 'bytes', size)
  local n = redis.call('HINCRBY', job, 'events', 1)
  redis.call('XADD', events, '0-' .. n, 'e', event, 'd', data)
  local ttl = redis.call('PTTL', job)
  if ttl > 0 then redis.call('PEXPIRE', events, ttl) end
  if final then redis.call('HSET', job, 'closed', 'true') end
  return n
end
